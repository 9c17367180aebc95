//! How far one bake's lightmaps are from another's (a reference) of the same scene and unwrap:
//! `cargo run --release --no-default-features --features baker,scenes --example compare_bakes -- REFERENCE_DIR DIR`.
//!
//! Both directories are `radiosity bake --out` folders. Texels are compared where the reference
//! has light (channels summed, E/π as stored); prints one JSON object with the RMS and the mean
//! absolute difference relative to the reference's mean, over all lightmaps together; on stderr,
//! the five lightmaps that hold most of the squared difference.

use std::path::Path;

fn main() -> Result<(), String> {
    let args: Vec<String> = std::env::args().collect();
    let [_, reference, candidate] = &args[..] else {
        return Err("usage: compare_bakes REFERENCE_DIR DIR".into());
    };
    use bevy_radiosity::io::output::{Manifest, read_entry_lightmaps};
    let read = |dir: &str| -> Result<(Manifest, Vec<_>), String> {
        let bytes = std::fs::read(Path::new(dir).join("manifest.json"))
            .map_err(|e| format!("{dir}: {e}"))?;
        let manifest: Manifest =
            serde_json::from_slice(&bytes).map_err(|e| format!("{dir}: {e}"))?;
        let files: Vec<String> = manifest.lightmaps.iter().map(|e| e.file.clone()).collect();
        let maps = read_entry_lightmaps(Path::new(dir), &manifest.lightmaps, &files)
            .map_err(|e| format!("{dir}: {e}"))?;
        Ok((manifest, maps))
    };
    let ((a, maps_a), (b, maps_b)) = (read(reference)?, read(candidate)?);
    let nodes = |m: &Manifest| {
        m.lightmaps
            .iter()
            .map(|e| e.node.clone())
            .collect::<Vec<_>>()
    };
    if nodes(&a) != nodes(&b) {
        return Err("the two bakes have lightmaps for different nodes".into());
    }
    let (mut squares, mut absolute, mut sum, mut count) = (0.0, 0.0, 0.0, 0usize);
    let mut per_file = Vec::new();
    for ((la, lb), file) in maps_a.iter().zip(&maps_b).zip(nodes(&a)) {
        if (la.width, la.height) != (lb.width, lb.height) {
            return Err(format!("{file}: sizes differ"));
        }
        let (mut file_squares, mut file_count) = (0.0, 0usize);
        for (ta, tb) in la.texels.iter().zip(&lb.texels) {
            let (va, vb) = (ta.element_sum(), tb.element_sum());
            if va > 0.0 {
                squares += (va - vb) * (va - vb);
                file_squares += (va - vb) * (va - vb);
                absolute += (va - vb).abs();
                sum += va;
                count += 1;
                file_count += 1;
            }
        }
        per_file.push((file_squares, file_count, file.clone()));
    }
    // Where the difference is: the files holding most of the squared difference, on stderr.
    per_file.sort_by(|a, b| b.0.total_cmp(&a.0));
    for (file_squares, file_count, file) in per_file.iter().take(5) {
        eprintln!(
            "{file}: {:.1}% of the squared difference over {file_count} texels",
            100.0 * file_squares / squares.max(1e-300)
        );
    }
    let mean = sum / count.max(1) as f64;
    println!(
        "{}",
        serde_json::json!({
            "texels": count,
            "rms_relative": (squares / count.max(1) as f64).sqrt() / mean,
            "mean_absolute_relative": absolute / count.max(1) as f64 / mean,
        })
    );
    Ok(())
}
