fn main() {
    let a: Vec<String> = std::env::args().skip(1).collect();
    let m: bevy_radiosity::output::Manifest =
        serde_json::from_slice(&std::fs::read(format!("{}/manifest.json", a[0])).unwrap()).unwrap();
    let (mut se, mut sr, mut n) = (0.0, 0.0, 0);
    for e in &m.lightmaps {
        let x =
            bevy_radiosity::output::read_exr(std::path::Path::new(&format!("{}/{}", a[0], e.file)))
                .unwrap();
        let y =
            bevy_radiosity::output::read_exr(std::path::Path::new(&format!("{}/{}", a[1], e.file)))
                .unwrap();
        for (p, q) in x.texels.iter().zip(&y.texels) {
            let l = q.element_sum();
            if l > 0.0 {
                se += (p.element_sum() - l).powi(2);
                sr += l * l;
                n += 1;
            }
        }
    }
    println!("relative RMS {:.4} over {n}", (se / sr).sqrt());
}
