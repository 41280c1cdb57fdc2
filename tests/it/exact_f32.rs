//! PNG rows shaded in f32 with an error bound carry the f64 path's bytes
//! (`src/render/exact_rows.rs`): random requests over every shape, floors,
//! shadows, spaces, 8 and 16 bits, exposures, views, sampling and light
//! kinds, each rendered twice (the job's default, every pixel in f64, and
//! with `job::Options::f32_bounded`) and compared byte for byte.

use serde_json::{json, Value};
use swatch::encode::Format;

/// xorshift64 (Marsaglia), seeded: the same requests on every run.
struct Rng(u64);

impl Rng {
    fn next(&mut self) -> u64 {
        let mut s = self.0;
        s ^= s << 13;
        s ^= s >> 7;
        s ^= s << 17;
        self.0 = s;
        s
    }
    /// Uniform in [0, 1).
    fn unit(&mut self) -> f64 {
        (self.next() >> 11) as f64 / (1u64 << 53) as f64
    }
    fn range(&mut self, lo: f64, hi: f64) -> f64 {
        lo + (hi - lo) * self.unit()
    }
    fn pick<'a, T>(&mut self, items: &'a [T]) -> &'a T {
        &items[(self.next() % items.len() as u64) as usize]
    }
    fn chance(&mut self, p: f64) -> bool {
        self.unit() < p
    }
    fn colour(&mut self, hi: f64) -> Value {
        json!([
            self.range(0.0, hi),
            self.range(0.0, hi),
            self.range(0.0, hi)
        ])
    }
    fn vector(&mut self, r: f64) -> Value {
        json!([self.range(-r, r), self.range(-r, r), self.range(-r, r)])
    }
}

fn material(rng: &mut Rng) -> Value {
    let ns = *rng.pick(&[0.0, 1.0, 2.0, 7.5, 30.0, 64.0, 500.0, 4000.0, 10000.0]);
    json!({
        "ka": rng.colour(1.0), "kd": rng.colour(1.0), "ks": rng.colour(1.0), "ns": ns
    })
}

fn light(rng: &mut Rng) -> Value {
    let scale = *rng.pick(&[0.2, 1.0, 4.0, 50.0, 1e4]);
    let attenuation = match rng.next() % 4 {
        0 => json!([1, 0, 0]),
        1 => json!([
            rng.range(0.0, 2.0),
            rng.range(0.0, 1.0),
            rng.range(0.0, 0.5)
        ]),
        2 => json!([1e-6, 0, rng.range(0.01, 1.0)]),
        _ => json!([0.2, 0.3, 0.1]),
    };
    let intensity = if rng.chance(0.2) {
        json!({ "kelvin": rng.range(1000.0, 40000.0), "scale": scale })
    } else {
        rng.colour(scale)
    };
    match rng.next() % 3 {
        0 => json!({
            "kind": "point", "position": rng.vector(5.0), "intensity": intensity,
            "attenuation": attenuation
        }),
        1 => json!({
            "kind": "spot", "position": rng.vector(5.0), "direction": rng.vector(1.0),
            "intensity": intensity, "attenuation": attenuation,
            "cutoff_deg": rng.range(5.0, 90.0),
            "exponent": *rng.pick(&[0.0, 1.0, 2.0, 3.5, 10.0, 100.0])
        }),
        _ => json!({
            "kind": "directional", "direction": rng.vector(1.0), "intensity": intensity
        }),
    }
}

fn request(rng: &mut Rng) -> Value {
    let geometry = *rng.pick(&["sphere", "torus", "cube", "cylinder"]);
    let lights: Vec<Value> = (0..rng.next() % 5).map(|_| light(rng)).collect();
    let mut output = json!({ "format": "png" });
    let space = *rng.pick(&["srgb", "srgb", "srgb", "display-p3", "rec2100-pq"]);
    output["space"] = space.into();
    if space != "rec2100-pq" && rng.chance(0.3) {
        output["bits"] = 16.into();
    }
    if rng.chance(0.4) {
        output["exposure"] = rng.range(-4.0, 4.0).into();
    }
    if rng.chance(0.1) {
        output["view"] = (*rng.pick(&["pbr-neutral", "aces-2.0"])).into();
    }
    let mut body = json!({
        "geometry": geometry,
        "width": 8 + rng.next() % 40,
        "height": 8 + rng.next() % 30,
        "samples": *rng.pick(&[1, 1, 1, 2, 4, 5]),
        "camera": {
            "position": [rng.range(-4.0, 4.0), rng.range(-1.0, 4.0), rng.range(2.5, 6.0)],
            "target": [0, rng.range(-0.5, 0.5), 0],
            "fov_deg": rng.range(20.0, 70.0)
        },
        "ambient": rng.colour(0.3),
        "material": material(rng),
        "lights": lights,
        "background": [rng.unit(), rng.unit(), rng.unit(), *rng.pick(&[0.0, 0.5, 1.0])],
        "output": output
    });
    if rng.chance(0.6) {
        body["floor"] = json!({ "material": material(rng) });
    }
    if rng.chance(0.15) {
        body["shadows"] = true.into();
    }
    if rng.chance(0.05) {
        body["samples"] = "auto".into();
    }
    body
}

/// 2,000 random requests: the f32 rows give the default (f64) job's PNG bytes.
#[test]
fn f32_rows_give_the_f64_bytes_for_random_requests() {
    let mut rng = Rng(0x5EED_F32E_0000_0001);
    let (mut compared, mut differing) = (0, Vec::new());
    // Requests whose rows the f32 path took, their pixels and the pixels
    // it traced again in f64: the comparison is not of two f64 renders.
    let (mut engaged, mut pixels, mut redone) = (0, 0, 0);
    while compared < 2000 {
        let body = request(&mut rng);
        let Ok(scene) = swatch::scene::parse(body.to_string().as_bytes()) else {
            continue;
        };
        let encoding = scene.output.encoding(Format::Png).expect("png");
        let run = |f32_bounded| {
            let options = swatch::job::Options {
                f32_bounded,
                ..Default::default()
            };
            swatch::job::run(&scene, &encoding, &options)
                .expect("renders")
                .bytes
        };
        if run(false) != run(true) {
            differing.push(body);
        }
        compared += 1;
        if let swatch::encode::Encoding::Png(png) = &encoding {
            let options = swatch::render::RenderOptions {
                monotone_codes: png.codes_are_monotone(),
                ..Default::default()
            };
            let per_row = scene.width as usize * swatch::encode::png::bytes_per_pixel(png);
            let counted = swatch::render::render_rows_counted(
                &scene,
                &options,
                per_row,
                |row, out: &mut [u8]| swatch::encode::png::quantise_rows(row, png, out),
                |_| {},
            );
            if let Ok(Some(n)) = counted {
                engaged += 1;
                pixels += scene.width as usize * scene.height as usize;
                redone += n;
            }
        }
    }
    eprintln!(
        "{compared} requests, {engaged} of them shaded in f32 rows, {:.3} % of their pixels traced again",
        100.0 * redone as f64 / pixels.max(1) as f64
    );
    assert!(
        engaged * 2 >= compared,
        "only {engaged} of {compared} requests took the f32 rows"
    );
    assert!(
        differing.is_empty(),
        "{} of {compared} requests differ, the first: {}",
        differing.len(),
        differing[0]
    );
}
