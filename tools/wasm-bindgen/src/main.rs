//! `landing-bindgen <module.wasm> <out-dir>`: what `wasm-bindgen --target web --out-dir
//! <out-dir> <module.wasm>` writes (the ES module, its TypeScript declarations and the
//! processed wasm), made by the same library at the same version.

use std::path::PathBuf;

use anyhow::{bail, Context, Result};
use wasm_bindgen_cli_support::Bindgen;

fn main() -> Result<()> {
    let args: Vec<PathBuf> = std::env::args_os().skip(1).map(PathBuf::from).collect();
    let [input, out_dir] = args.as_slice() else {
        bail!("usage: landing-bindgen <module.wasm> <out-dir>");
    };
    if !input.is_file() {
        bail!("{}: no such wasm module", input.display());
    }
    Bindgen::new()
        .input_path(input)
        .web(true)?
        .typescript(true)
        // The CLI's default, not the library's: `init()` without arguments fetches the
        // `_bg.wasm` beside the module (`new URL(..., import.meta.url)`).
        .omit_default_module_path(false)
        .generate(out_dir)
        .with_context(|| {
            format!("generating bindings for {} in {}", input.display(), out_dir.display())
        })
}
