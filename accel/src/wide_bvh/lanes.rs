//! The child boxes of a wide node as SIMD lanes, and the box test of all children at
//! once: [`crate::intersect::ray_box`] lane by lane, with the same f32 operations, so it
//! accepts exactly the boxes the scalar test accepts and returns the same entry
//! distances.
//!
//! Why it is the same: glam's `Vec3::min(a, b)` is `if a < b { a } else { b }` per
//! component, which is what `minps(a, b)` computes (`fast_min` here), NaN included, and
//! likewise for `max`. The four reductions (`t_enter`, `t_exit`) use `f32::max`/`min` in
//! the scalar test, which differ from `maxps` only when a lane is NaN; a NaN can only
//! come from `0 * inf` (zero direction with the origin on a slab plane, selected away
//! exactly as in the scalar test), from a non-finite ray, from a subnormal direction
//! component (whose `1/dir` is infinite without the on-plane rule), or from a NaN box
//! coordinate. Boxes with a NaN coordinate are stored as the infinite box (collapse.rs:
//! always accepted, so still conservative), and rays with a non-finite origin or
//! direction, or a subnormal direction component, take the scalar `ray_box` per lane.
//!
//! Near and far planes by ray octant: on an axis where `1/dir` is finite and nonzero,
//! `lo <= hi` gives `(lo - o) * inv <= (hi - o) * inv` for `inv > 0` (rounding is
//! monotone) and the reverse for `inv < 0`, so the per-axis `min`/`max` of the scalar
//! test is the selection of one of the two products, chosen once per ray ([`Axis`]).
//! Zeros of either sign can differ between the two forms only where the entry or exit
//! is zero; the entry's last `max` with `+0` and the `<=` compare do not see the sign.
//! Child slots past a node's count are masked out, so their boxes (which are not
//! ordered) never matter. Axes with a zero direction component keep `min`/`max` and the
//! on-plane rule (subnormal components never reach the lanes, see above).

use crate::intersect::{ray_box, Ray, SLAB_GAMMA3};
use ::wide::{f32x4, f32x8};
use glam::Vec3;

/// The ray splatted into lanes, with what the box test needs per ray.
#[derive(Clone, Copy, Debug)]
pub struct RayLanes<F> {
    pub(super) o: [F; 3],
    pub(super) inv: [F; 3],
    /// `dir[k] == 0` (either sign): the on-plane case of `ray_box` applies on axis k.
    pub(super) zero: [bool; 3],
    /// Which plane is the near one on each axis (module docs).
    pub(super) axis: [Axis; 3],
    /// Finite origin and direction: no NaN can arise in the lanes (module docs).
    pub(super) finite: bool,
}

/// On one axis of a ray: which slab plane the ray enters first.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Axis {
    /// `1/dir > 0` and finite: the box's `lo` plane is the near one.
    LoNear,
    /// `1/dir < 0` and finite: the `hi` plane is the near one.
    HiNear,
    /// `1/dir` infinite (a zero direction component): `min`/`max` and the on-plane rule.
    Either,
}

impl Axis {
    #[inline(always)]
    pub fn of(inv: f32) -> Axis {
        if !inv.is_finite() || inv == 0.0 {
            Axis::Either
        } else if inv > 0.0 {
            Axis::LoNear
        } else {
            Axis::HiNear
        }
    }
}

/// One width of wide node: its float lanes, child slots and box test.
pub trait Lanes: Copy + Send + Sync + 'static {
    /// Children per node.
    const N: usize;
    /// `N` f32 lanes.
    type F: Copy + Send + Sync + std::fmt::Debug;
    /// `N` child references.
    type Idx: Copy + Send + Sync + std::fmt::Debug + AsRef<[u32]> + AsMut<[u32]>;
    fn idx(v: u32) -> Self::Idx;
    /// `v` (at most `N` values) in the first lanes, `pad` in the rest.
    fn pack(v: &[f32], pad: f32) -> Self::F;
    fn lanes(f: &Self::F) -> &[f32];
    fn splat_ray(ray: &Ray) -> RayLanes<Self::F>;
    /// Bit `i` set where `ray_box(ray, child i, t_max)` accepts the child; the entry
    /// distances of those lanes (others are meaningless).
    fn hit(
        r: &RayLanes<Self::F>,
        ray: &Ray,
        lo: &[Self::F; 3],
        hi: &[Self::F; 3],
        t_max: f32,
    ) -> (u32, Self::F);
}

/// The box test the traversal uses for nodes of width `L`: [`Portable`] (the `wide`
/// lanes of [`Lanes::hit`]) everywhere, or an instruction set chosen at run time
/// (`avx.rs`), which must return the same bits.
pub trait BoxTest<L: Lanes> {
    fn hit(
        r: &RayLanes<L::F>,
        ray: &Ray,
        lo: &[L::F; 3],
        hi: &[L::F; 3],
        t_max: f32,
    ) -> (u32, L::F);
}

/// [`Lanes::hit`], compiled for the build's baseline target.
pub struct Portable;

impl<L: Lanes> BoxTest<L> for Portable {
    #[inline(always)]
    fn hit(
        r: &RayLanes<L::F>,
        ray: &Ray,
        lo: &[L::F; 3],
        hi: &[L::F; 3],
        t_max: f32,
    ) -> (u32, L::F) {
        L::hit(r, ray, lo, hi, t_max)
    }
}

macro_rules! lanes_impl {
    ($name:ident, $f:ty, $n:expr, $doc:expr) => {
        #[doc = $doc]
        #[derive(Clone, Copy, Debug)]
        pub struct $name;

        impl Lanes for $name {
            const N: usize = $n;
            type F = $f;
            type Idx = [u32; $n];
            #[inline(always)]
            fn idx(v: u32) -> Self::Idx {
                [v; $n]
            }
            fn pack(v: &[f32], pad: f32) -> $f {
                assert!(v.len() <= $n);
                let mut a = [pad; $n];
                a[..v.len()].copy_from_slice(v);
                <$f>::from_array(a)
            }
            #[inline(always)]
            fn lanes(f: &$f) -> &[f32] {
                f.as_array()
            }
            #[inline(always)]
            fn splat_ray(ray: &Ray) -> RayLanes<$f> {
                let s = |v: Vec3| [<$f>::splat(v.x), <$f>::splat(v.y), <$f>::splat(v.z)];
                RayLanes {
                    o: s(ray.origin),
                    inv: s(ray.inv_dir),
                    zero: [ray.dir.x == 0.0, ray.dir.y == 0.0, ray.dir.z == 0.0],
                    axis: [
                        Axis::of(ray.inv_dir.x),
                        Axis::of(ray.inv_dir.y),
                        Axis::of(ray.inv_dir.z),
                    ],
                    // A subnormal direction component has an infinite `1/dir` without
                    // the on-plane rule (which asks `dir == 0`): `0 * inf` can then
                    // reach the reductions, where `maxps` and `f32::max` differ, so
                    // such rays take the scalar test too.
                    finite: ray.origin.is_finite()
                        && ray.dir.is_finite()
                        && (0..3).all(|k| ray.dir[k] == 0.0 || ray.inv_dir[k].is_finite()),
                }
            }
            #[inline(always)]
            fn hit(
                r: &RayLanes<$f>,
                ray: &Ray,
                lo: &[$f; 3],
                hi: &[$f; 3],
                t_max: f32,
            ) -> (u32, $f) {
                if !r.finite {
                    return scalar_hit::<$n, $f>(
                        ray,
                        lo.map(|x| x.to_array()),
                        hi.map(|x| x.to_array()),
                        t_max,
                        <$f>::from_array,
                    );
                }
                let mut tn = [<$f>::ZERO; 3];
                let mut tf = [<$f>::ZERO; 3];
                for k in 0..3 {
                    let t0 = (lo[k] - r.o[k]) * r.inv[k];
                    let t1 = (hi[k] - r.o[k]) * r.inv[k];
                    let (n, f) = match r.axis[k] {
                        Axis::LoNear => (t0, t1),
                        Axis::HiNear => (t1, t0),
                        Axis::Either => {
                            let mut n = t0.fast_min(t1);
                            let mut f = t0.fast_max(t1);
                            if r.zero[k] {
                                let on = r.o[k].simd_eq(lo[k]) | r.o[k].simd_eq(hi[k]);
                                n = on.select(<$f>::NEG_INFINITY, n);
                                f = on.select(<$f>::INFINITY, f);
                            }
                            (n, f)
                        }
                    };
                    tn[k] = n;
                    tf[k] = f;
                }
                let t_enter = tn[0].fast_max(tn[1]).fast_max(tn[2]).fast_max(<$f>::ZERO);
                let t_exit = tf[0]
                    .fast_min(tf[1])
                    .fast_min(tf[2])
                    .fast_min(<$f>::splat(t_max))
                    * <$f>::splat(1.0 + 2.0 * SLAB_GAMMA3);
                (t_enter.simd_le(t_exit).to_bitmask() as u32, t_enter)
            }
        }
    };
}

lanes_impl!(
    L4,
    f32x4,
    4,
    "4-wide nodes (`f32x4`: one SSE register per coordinate)."
);
lanes_impl!(
    L8,
    f32x8,
    8,
    "8-wide nodes (`f32x8`: two SSE registers in the baseline build; `avx.rs` runs them in one AVX register where the CPU has it)."
);

/// The scalar `ray_box` per lane, for rays with a non-finite origin or direction.
#[cold]
fn scalar_hit<const N: usize, F>(
    ray: &Ray,
    lo: [[f32; N]; 3],
    hi: [[f32; N]; 3],
    t_max: f32,
    to_f: impl Fn([f32; N]) -> F,
) -> (u32, F) {
    let mut mask = 0;
    let mut dist = [0.0f32; N];
    for i in 0..N {
        let min = Vec3::new(lo[0][i], lo[1][i], lo[2][i]);
        let max = Vec3::new(hi[0][i], hi[1][i], hi[2][i]);
        if let Some(t) = ray_box(ray, min, max, t_max) {
            mask |= 1 << i;
            dist[i] = t;
        }
    }
    (mask, to_f(dist))
}

#[cfg(test)]
pub(super) mod tests {
    use super::*;
    use rand::{Rng, SeedableRng};
    use rand_chacha::ChaCha8Rng;

    /// Random child boxes on a quarter grid (`lo`, `hi` per child): signed zeros on
    /// either plane (the octant form's zero case), 5% infinite boxes, and with `nan` a
    /// NaN coordinate in 1% of them.
    pub(in crate::wide_bvh) fn random_children(
        rng: &mut ChaCha8Rng,
        n: usize,
        nan: bool,
    ) -> (Vec<[f32; 3]>, Vec<[f32; 3]>) {
        let grid = |rng: &mut ChaCha8Rng| (rng.gen_range(-8i32..8) as f32) * 0.25;
        let mut lo = vec![[0.0f32; 3]; n];
        let mut hi = vec![[0.0f32; 3]; n];
        for i in 0..n {
            for k in 0..3 {
                let (a, b) = (grid(rng), grid(rng));
                lo[i][k] = a.min(b);
                hi[i][k] = a.max(b);
                if lo[i][k] == 0.0 && rng.gen_bool(0.5) {
                    lo[i][k] = -0.0;
                }
                if hi[i][k] == 0.0 && rng.gen_bool(0.5) {
                    hi[i][k] = -0.0;
                }
                if nan && rng.gen_bool(0.01) {
                    if rng.gen_bool(0.5) {
                        lo[i][k] = f32::NAN;
                    } else {
                        hi[i][k] = f32::NAN;
                    }
                }
            }
            if rng.gen_bool(0.05) {
                lo[i] = [f32::NEG_INFINITY; 3];
                hi[i] = [f32::INFINITY; 3];
            }
        }
        (lo, hi)
    }

    /// A random ray from the grid and its `t_max`: zero direction components of either
    /// sign (30%), subnormal ones (`1/dir` infinite without a zero), signed-zero
    /// origins, 2% non-finite origins, half the rays with a finite `t_max`.
    pub(in crate::wide_bvh) fn random_ray(rng: &mut ChaCha8Rng) -> (Ray, f32) {
        let grid = |rng: &mut ChaCha8Rng| (rng.gen_range(-8i32..8) as f32) * 0.25;
        let mut o = Vec3::new(grid(rng), grid(rng), grid(rng));
        let mut d = Vec3::new(
            rng.gen_range(-1.0..1.0),
            rng.gen_range(-1.0..1.0),
            rng.gen_range(-1.0..1.0),
        );
        for k in 0..3 {
            if rng.gen_bool(0.3) {
                d[k] = if rng.gen_bool(0.5) { 0.0 } else { -0.0 };
            } else if rng.gen_bool(0.05) {
                d[k] = if rng.gen_bool(0.5) { 1e-40 } else { -1e-40 };
            }
            if o[k] == 0.0 && rng.gen_bool(0.5) {
                o[k] = -0.0;
            }
        }
        if rng.gen_bool(0.02) {
            o.x = f32::INFINITY;
        }
        let t_max = if rng.gen_bool(0.5) {
            f32::INFINITY
        } else {
            rng.gen_range(0.0..3.0)
        };
        (Ray::new(o, d), t_max)
    }

    /// Lane results equal the scalar `ray_box` on random boxes and rays, including zero
    /// direction components with the origin on a box plane, degenerate (flat) boxes,
    /// infinite boxes and finite `t_max`.
    fn lanes_equal_scalar<L: Lanes>() {
        let mut rng = ChaCha8Rng::seed_from_u64(3);
        let mut accepted = 0;
        for _ in 0..20_000 {
            let (lo, hi) = random_children(&mut rng, L::N, false);
            let (ray, t_max) = random_ray(&mut rng);
            let col = |v: &[[f32; 3]], k: usize| {
                L::pack(&v.iter().map(|p| p[k]).collect::<Vec<_>>(), 0.0)
            };
            let (l, h) = (
                [col(&lo, 0), col(&lo, 1), col(&lo, 2)],
                [col(&hi, 0), col(&hi, 1), col(&hi, 2)],
            );
            let (mask, dist) = L::hit(&L::splat_ray(&ray), &ray, &l, &h, t_max);
            for i in 0..L::N {
                let want = ray_box(&ray, Vec3::from(lo[i]), Vec3::from(hi[i]), t_max);
                let got = (mask >> i & 1 == 1).then(|| L::lanes(&dist)[i]);
                // `==` on the distances: a -0.0 entry is the same entry as +0.0.
                assert_eq!(
                    got, want,
                    "lane {i} {ray:?} {:?} {:?} t_max {t_max}",
                    lo[i], hi[i]
                );
                accepted += want.is_some() as usize;
            }
        }
        assert!(accepted > 10_000, "only {accepted} accepted lanes");
    }

    #[test]
    fn l4_equals_scalar_ray_box() {
        lanes_equal_scalar::<L4>();
    }

    #[test]
    fn l8_equals_scalar_ray_box() {
        lanes_equal_scalar::<L8>();
    }
}
