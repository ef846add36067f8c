//! Published frames come already cropped and thresholded (the 127-pin MG400 set: 256×256,
//! only 0 and 255). They are used as they are, resized to the networks' inputs: the scene's
//! crop, made for raw frames, is not applied, so a crop that does not fit them is no error.

use image::{GrayImage, Luma};
use tacpalm::training::load_inputs;
use tacpalm_perception::dataset::{IMAGES_DIR, TARGETS_FILE, read_table};
use tacpalm_sensor::preprocess::{Crop, Preprocessing};

#[test]
fn binary_256_frames_load_at_every_input_size_despite_a_crop_that_does_not_fit() {
    let dir = tempfile::tempdir().unwrap();
    std::fs::create_dir_all(dir.path().join(IMAGES_DIR)).unwrap();
    let mut rows = String::from("image_name,pose_y,pose_Rz\n");
    for n in 0..3u32 {
        // A thin bright ring of pins on dark, as a real thresholded frame.
        let mut frame = GrayImage::new(256, 256);
        for k in 0..40 {
            frame.put_pixel(20 + 5 * k + n, 128, Luma([255]));
        }
        frame
            .save(dir.path().join(IMAGES_DIR).join(format!("image_{n}.png")))
            .unwrap();
        rows.push_str(&format!("image_{n}.png,{n}.0,-{n}.5\n"));
    }
    std::fs::write(dir.path().join(TARGETS_FILE), rows).unwrap();
    let table = read_table(&dir.path().join(TARGETS_FILE), &dir.path().join(IMAGES_DIR)).unwrap();
    // The synthetic scene's crop: 222×222 at (49, 9) does not fit a 256×256 frame's width.
    let raw_only = Preprocessing::bristol(Some(Crop {
        x: 49,
        y: 9,
        width: 222,
        height: 222,
    }));
    let inputs = load_inputs(&table, &raw_only, &[128, 64]).expect("binary frames load");
    for px in [128usize, 64] {
        let frames = inputs.at(px).unwrap();
        assert_eq!(frames.dims(), &[3, 1, px, px]);
        let max = frames.max_all().unwrap().to_scalar::<f32>().unwrap();
        assert!(max > 0.0, "the pins survive the area resize at {px}");
    }
}
