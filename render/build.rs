// Links the Embree 4 library that scripts/setup.sh unpacked into <workspace>/.embree
// (or the folder named by EMBREE_DIR), with an rpath to it and one relative to the
// binary (target/<profile>/ -> ../../.embree) so a copied tree still finds it.
fn main() {
    let manifest = std::path::PathBuf::from(std::env::var("CARGO_MANIFEST_DIR").unwrap());
    let dir = std::env::var("EMBREE_DIR")
        .map(std::path::PathBuf::from)
        .unwrap_or_else(|_| manifest.parent().unwrap().join(".embree"));
    if !dir.join("libembree4.so").exists() {
        println!(
            "cargo:warning=Embree 4 not found in {} (run scripts/setup.sh, or set EMBREE_DIR)",
            dir.display()
        );
    }
    println!("cargo:rerun-if-env-changed=EMBREE_DIR");
    println!("cargo:rustc-link-search=native={}", dir.display());
    println!("cargo:rustc-link-arg=-Wl,-rpath,{}", dir.display());
    println!("cargo:rustc-link-arg=-Wl,-rpath,$ORIGIN/../../.embree");
    println!("cargo:rustc-link-arg=-Wl,-rpath,$ORIGIN/../../../.embree");
}
