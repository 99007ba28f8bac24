//! In headless Chromium: mount the app on an element, let it draw, read the 3D view's
//! pixels back from the GPU and check that a tree is in them.
//!
//! The test script runs this twice, with `tests/webdriver/webgpu.json` (WebGPU on
//! SwiftShader) and `tests/webdriver/webgl2.json` (no adapter: WebGL2), setting
//! `TREESKETCH_EXPECT_BACKEND` to the backend each run must get.
#![cfg(target_arch = "wasm32")]
#![allow(clippy::unwrap_used, clippy::expect_used)] // tests fail loudly

use wasm_bindgen::{JsCast as _, JsValue};
use wasm_bindgen_test::{wasm_bindgen_test, wasm_bindgen_test_configure};

wasm_bindgen_test_configure!(run_in_browser);

async fn sleep_ms(ms: i32) {
    let promise = js_sys::Promise::new(&mut |resolve, _| {
        web_sys::window()
            .unwrap()
            .set_timeout_with_callback_and_timeout_and_arguments_0(&resolve, ms)
            .unwrap();
    });
    wasm_bindgen_futures::JsFuture::from(promise).await.unwrap();
}

fn get(obj: &JsValue, key: &str) -> JsValue {
    js_sys::Reflect::get(obj, &JsValue::from_str(key)).unwrap()
}

async fn mount_example(name: &str, w: u32, h: u32) -> treesketch_web::Handle {
    let document = web_sys::window().unwrap().document().unwrap();
    let div = document.create_element("div").unwrap();
    div.set_attribute("style", &format!("width:{w}px;height:{h}px")).unwrap();
    document.body().unwrap().append_child(&div).unwrap();
    let options = js_sys::Object::new();
    js_sys::Reflect::set(&options, &"example".into(), &name.into()).unwrap();
    js_sys::Reflect::set(&options, &"autosave".into(), &false.into()).unwrap();
    let handle = treesketch_web::mount(div, options.into()).await.map_err(JsValue::from).unwrap();
    for _ in 0..300 {
        let stats: serde_json::Value =
            serde_json::from_str(&handle.stats().map_err(JsValue::from).unwrap()).unwrap();
        if stats["frames"].as_u64().unwrap_or(0) > 0 {
            break;
        }
        sleep_ms(20).await;
    }
    handle
}

#[wasm_bindgen_test]
async fn mounts_and_renders_a_tree() {
    let handle = mount_example("oak", 640, 480).await;
    let backend = handle.backend().map_err(JsValue::from).unwrap();
    // Set at build time by the test script; a run without it is not a run of this test.
    let Some(expected) = option_env!("TREESKETCH_EXPECT_BACKEND") else {
        panic!("build with TREESKETCH_EXPECT_BACKEND set to the backend this run must get (WebGPU or WebGL2)")
    };
    assert_eq!(backend, expected, "graphics backend");
    let image = handle.read_pixels(None, None).await.map_err(JsValue::from).unwrap();
    let width = get(&image, "width").as_f64().unwrap() as usize;
    let height = get(&image, "height").as_f64().unwrap() as usize;
    let data: Vec<u8> = get(&image, "data").unchecked_into::<js_sys::Uint8Array>().to_vec();
    assert_eq!(data.len(), width * height * 4);
    // The view is the canvas minus the side panel; at least a few hundred pixels wide.
    assert!(width > 200 && height > 200, "{width}x{height}");

    let px = |x: usize, y: usize| {
        let i = (y * width + x) * 4;
        [data[i] as i32, data[i + 1] as i32, data[i + 2] as i32]
    };
    let is_bark = |[r, g, b]: [i32; 3]| r > b + 15 && g > b && r < 200 && g < r;
    let is_sky = |[r, _g, b]: [i32; 3]| b > r + 20 && b > 150;
    let (mut bark, mut sky) = (0usize, 0usize);
    for y in 0..height {
        for x in 0..width {
            let p = px(x, y);
            bark += is_bark(p) as usize;
            sky += is_sky(p) as usize;
        }
    }
    let total = width * height;
    assert!(bark > total / 100, "{backend}: tree pixels {bark} of {total}");
    assert!(sky > total / 5, "{backend}: sky pixels {sky} of {total}");
    // The trunk stands in the middle of the view, the top corners are sky.
    let trunk = (height / 2..height * 9 / 10).filter(|&y| is_bark(px(width / 2, y))).count();
    assert!(trunk > height / 10, "{backend}: trunk pixels in the centre column: {trunk}");
    assert!(is_sky(px(3, 3)) && is_sky(px(width - 4, 3)), "{backend}: sky in the top corners");
    handle.destroy();
}

#[wasm_bindgen_test]
async fn two_instances_do_not_share_state() {
    let a = mount_example("oak", 400, 300).await;
    let b = mount_example("minimal", 400, 300).await;
    let sa: serde_json::Value = serde_json::from_str(&a.stats().map_err(JsValue::from).unwrap()).unwrap();
    let sb: serde_json::Value = serde_json::from_str(&b.stats().map_err(JsValue::from).unwrap()).unwrap();
    assert_eq!(sb["strokes"], 3);
    assert!(sa["strokes"].as_u64().unwrap() > 3);
    b.load(r#"{"strokes":[{"points":[[400,545],[400,300]]}]}"#).map_err(JsValue::from).unwrap();
    let sa2: serde_json::Value = serde_json::from_str(&a.stats().map_err(JsValue::from).unwrap()).unwrap();
    assert_eq!(sa, sa2, "loading into one instance leaves the other alone");
    assert!(b.load("{ broken").is_err());
    a.destroy();
    b.destroy();
}
