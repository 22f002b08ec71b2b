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
        let document = web_sys::window()
            .and_then(|w| w.document())
            .ok_or_else(|| JsError::new("no document: the live view runs only in a browser page"))?;
        let canvas = document
            .get_element_by_id(canvas_id)
            .ok_or_else(|| JsError::new(&format!("no element with id `{canvas_id}`")))?
            .dyn_into::<web_sys::HtmlCanvasElement>()
            .map_err(|_| JsError::new(&format!("element `{canvas_id}` is not a <canvas>")))?;
        let options = js_sys::Object::new();
        for (key, value) in [("antialias", true), ("depth", true), ("alpha", false), ("preserveDrawingBuffer", false)] {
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
        let context = three_d::Context::from_gl_context(Arc::new(gl))
            .map_err(|e| JsError::new(&format!("three-d could not use the WebGL2 context: {e}")))?;
        Ok(Self { canvas, context })
    }

    /// The drawing buffer's size in pixels (the page keeps it matched to the layout size).
    pub fn size_px(&self) -> (u32, u32) {
        (self.canvas.width().max(1), self.canvas.height().max(1))
    }
}
