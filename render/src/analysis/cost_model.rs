//! The cost model of the `auto` method: per method, predicted milliseconds
//! `a + b * triangles + c * covered_pixels` (the analysis' measures), fitted by
//! `bench fit-cost-model` and shipped as `assets/cost_model.json`.

use serde::{Deserialize, Serialize};

/// One method's fitted cost: `predicted_ms = a + b * triangles + c * covered_pixels`
/// at the model's image size. Every row of the fit has that size, so `a` holds the
/// per-frame cost that scales with the image (ray generation, rays that miss, clearing
/// and resolving the buffers) as well as any fixed overhead; [`CostModel::predict_ms`]
/// scales it by the pixel count when predicting for another size.
#[derive(Clone, Debug, Serialize, Deserialize, PartialEq)]
pub struct MethodCost {
    pub method: String,
    pub gpu: bool,
    pub a: f64,
    pub b: f64,
    pub c: f64,
    /// Rows of the fit.
    pub rows: usize,
    /// R² of log(predicted) against log(measured) over those rows.
    pub r2_log: f64,
    /// Mean of |predicted / measured - 1| over those rows.
    pub mean_abs_rel_err: f64,
}

impl MethodCost {
    /// The prediction at the model's image size.
    pub fn predict_ms(&self, triangles: f64, covered_pixels: f64) -> f64 {
        self.a + self.b * triangles + self.c * covered_pixels
    }
}

/// The cost model `bench fit-cost-model` writes (assets/cost_model.json).
#[derive(Clone, Debug, Serialize, Deserialize, PartialEq)]
pub struct CostModel {
    /// The results file it was fitted from.
    pub source: String,
    /// The machine of those results (GPU adapter; CPU).
    pub gpu_adapter: String,
    pub cpu: String,
    pub width: u32,
    pub height: u32,
    /// How the coefficients were fitted.
    pub fit: String,
    pub methods: Vec<MethodCost>,
    /// Over the (scene, view) pairs of the source: mean and max regret (%) of the
    /// model's pick against the measured fastest, GPU candidates and CPU candidates.
    pub regret_gpu_mean_pct: f64,
    pub regret_gpu_max_pct: f64,
    pub regret_cpu_mean_pct: f64,
    pub regret_cpu_max_pct: f64,
}

/// The model shipped with the crate.
pub const COST_MODEL_JSON: &str = include_str!("../../../assets/cost_model.json");

impl CostModel {
    pub fn shipped() -> CostModel {
        serde_json::from_str(COST_MODEL_JSON).expect("assets/cost_model.json is a cost model")
    }

    /// Predicted milliseconds of `m` for an image of `pixels` pixels: the constant term
    /// scaled by `pixels / (width * height)` of the fit (see [`MethodCost`]).
    pub fn predict_ms(
        &self,
        m: &MethodCost,
        triangles: f64,
        covered_pixels: f64,
        pixels: f64,
    ) -> f64 {
        let fit_pixels = self.width as f64 * self.height as f64;
        let scale = if fit_pixels > 0.0 {
            pixels / fit_pixels
        } else {
            1.0
        };
        m.a * scale + m.b * triangles + m.c * covered_pixels
    }
}
