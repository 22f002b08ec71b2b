//! Turns a page's `<canvas>` into a three-d context (WebGL2), without winit: the page's
//! JavaScript owns the animation loop and calls in once per frame.

use std::sync::Arc;

use wasm_bindgen::{JsCast, JsError, JsValue};

/// The canvas element and the three-d context drawing into it.
pub struct CanvasContext {
    pub canvas: web_sys::HtmlCanvasElement,
    pub context: three_d::Context,
}

impl CanvasContext {
    pub fn from_canvas_id(canvas_id: &str) -> Result<Self, JsError> {
        let document = web_sys::window().and_then(|w| w.document()).ok_or_else(|| {
            JsError::new("no document: the live view runs only in a browser page")
        })?;
        let canvas = document
            .get_element_by_id(canvas_id)
            .ok_or_else(|| JsError::new(&format!("no element with id `{canvas_id}`")))?
            .dyn_into::<web_sys::HtmlCanvasElement>()
            .map_err(|_| JsError::new(&format!("element `{canvas_id}` is not a <canvas>")))?;
        // Multisampling costs a software rasteriser (headless Chromium's SwiftShader)
        // about half its frame rate; a GPU does it nearly for free.
        let antialias = !is_software_renderer(&document);
        let options = js_sys::Object::new();
        for (key, value) in [
            ("antialias", antialias),
            ("depth", true),
            ("alpha", false),
            ("preserveDrawingBuffer", false),
        ] {
            js_sys::Reflect::set(&options, &JsValue::from_str(key), &JsValue::from_bool(value))
                .map_err(|_| JsError::new("could not build WebGL2 context options"))?;
        }
        let webgl2 = canvas
            .get_context_with_context_options("webgl2", &options)
            .map_err(|e| JsError::new(&format!("getContext('webgl2') threw: {e:?}")))?
            .ok_or_else(|| JsError::new("this browser gives no WebGL2 context"))?
            .dyn_into::<web_sys::WebGl2RenderingContext>()
            .map_err(|_| JsError::new("getContext('webgl2') returned something else"))?;
        let gl = three_d::context::Context::from_webgl2_context(webgl2);
        // three-d's API takes an Arc; wasm32 here has one thread.
        #[allow(clippy::arc_with_non_send_sync)]
        let gl = Arc::new(gl);
        let context = three_d::Context::from_gl_context(gl)
            .map_err(|e| JsError::new(&format!("three-d could not use the WebGL2 context: {e}")))?;
        Ok(Self { canvas, context })
    }

    /// The drawing buffer's size in pixels (the page keeps it matched to the layout size).
    pub fn size_px(&self) -> (u32, u32) {
        (self.canvas.width().max(1), self.canvas.height().max(1))
    }
}

/// Whether WebGL2 here is a CPU rasteriser, probed on a throwaway canvas (the real
/// one's context options are fixed by its first `getContext`).
fn is_software_renderer(document: &web_sys::Document) -> bool {
    // WEBGL_debug_renderer_info's UNMASKED_RENDERER_WEBGL.
    const UNMASKED_RENDERER_WEBGL: u32 = 0x9246;
    let probe = || -> Option<String> {
        let canvas = document
            .create_element("canvas")
            .ok()?
            .dyn_into::<web_sys::HtmlCanvasElement>()
            .ok()?;
        let gl = canvas
            .get_context("webgl2")
            .ok()??
            .dyn_into::<web_sys::WebGl2RenderingContext>()
            .ok()?;
        gl.get_extension("WEBGL_debug_renderer_info").ok()??;
        let renderer = gl.get_parameter(UNMASKED_RENDERER_WEBGL).ok()?.as_string();
        if let Ok(Some(lose)) = gl.get_extension("WEBGL_lose_context") {
            let _ = js_sys::Reflect::get(&lose, &JsValue::from_str("loseContext"))
                .ok()
                .and_then(|f| f.dyn_into::<js_sys::Function>().ok())
                .map(|f| f.call0(&lose));
        }
        renderer
    };
    probe().is_some_and(|r| {
        let r = r.to_ascii_lowercase();
        r.contains("swiftshader") || r.contains("llvmpipe") || r.contains("software")
    })
}
