// Embree 4 (from scripts/setup.sh) is linked by `render`; a library's build script
// cannot give rpaths to the binaries that use it, so every final crate sets them: the
// workspace's .embree/ (or $EMBREE_DIR), and paths relative to target/<profile>/
// (and target/<profile>/deps/ for test binaries) so a copied tree still finds it.
fn main() {
    let ws = std::path::Path::new(env!("CARGO_MANIFEST_DIR"))
        .parent()
        .unwrap()
        .join(".embree");
    let dir = std::env::var("EMBREE_DIR").unwrap_or_else(|_| ws.display().to_string());
    println!("cargo:rerun-if-env-changed=EMBREE_DIR");
    println!("cargo:rustc-link-arg=-Wl,-rpath,{dir}");
    println!("cargo:rustc-link-arg=-Wl,-rpath,$ORIGIN/../../.embree");
    println!("cargo:rustc-link-arg=-Wl,-rpath,$ORIGIN/../../../.embree");
}
