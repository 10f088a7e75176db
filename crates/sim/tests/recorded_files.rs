//! The recording loader against malformed and extreme trajectory files:
//! thousands of them, written to disk and read back as a scenario would
//! read them. None may panic; every refusal names the file, a line and a
//! column; every file accepted replays to finite positions inside `Q`.

use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use std::io::Write;
use std::path::Path;
use std::sync::Arc;
use swarmtrack_core::{Area, TargetMotion, TargetParams, Vec2};
use swarmtrack_sim::recorded::{Recording, Replay};

const AREA: Area = Area { e_min: 0.0, e_max: 105.0, n_min: 0.0, n_max: 68.0 };

/// A valid file: `ids` objects sampled at 10 Hz for `samples` frames.
fn valid(ids: usize, samples: usize, rng: &mut ChaCha8Rng) -> Vec<String> {
    let mut lines = vec!["t,id,kind,x,y".to_string()];
    for f in 0..samples {
        for i in 0..ids {
            let x: f64 = rng.random_range(-55.0..55.0);
            let y: f64 = rng.random_range(-36.0..36.0);
            let kind = if i == 0 { "ball" } else { "player" };
            lines.push(format!("{:.1},{},{kind},{x:.3},{y:.3}", 100.0 + f as f64 / 10.0, 1000 + i));
        }
    }
    lines
}

/// One malformed or extreme variant of a valid file (case `c`).
fn variant(c: usize, rng: &mut ChaCha8Rng) -> (Vec<u8>, &'static str) {
    let mut lines = valid(rng.random_range(1..6), rng.random_range(1..20), rng);
    let pick = |rng: &mut ChaCha8Rng, lines: &Vec<String>| rng.random_range(1..lines.len());
    let set_field = |line: &mut String, field: usize, value: &str| {
        let mut f: Vec<String> = line.split(',').map(str::to_string).collect();
        if field < f.len() {
            f[field] = value.to_string();
        }
        *line = f.join(",");
    };
    let bad_numbers = ["NaN", "nan", "inf", "-inf", "", "abc", "1e400", "-1e400", "1,5", "0x10", "1e7", "-2e6", " "];
    let label = match c % 16 {
        0 => {
            // a required column missing from the header (and the rows)
            let col = [0, 1, 3, 4][rng.random_range(0..4)];
            for l in lines.iter_mut() {
                let mut f: Vec<&str> = l.split(',').collect();
                f.remove(col);
                *l = f.join(",");
            }
            "missing column"
        }
        1 => {
            let at = pick(rng, &lines);
            let field = [0, 3, 4][rng.random_range(0..3)];
            set_field(&mut lines[at], field, bad_numbers[rng.random_range(0..bad_numbers.len())]);
            "bad number"
        }
        2 => {
            let at = pick(rng, &lines);
            let huge = ["1e308", "-1e308", "1.7976931348623157e308", "1e30", "9e99"][rng.random_range(0..5)];
            set_field(&mut lines[at], rng.random_range(3..5), huge);
            "huge value"
        }
        3 => {
            // a row repeated: a duplicated time for that id
            let at = pick(rng, &lines);
            let row = lines[at].clone();
            lines.insert(at + 1, row);
            "duplicated time"
        }
        4 => {
            // a row moved before an earlier one of its id: decreasing times
            let mut l = lines.split_off(1);
            l.reverse();
            lines.extend(l);
            "decreasing time"
        }
        5 => {
            let at = pick(rng, &lines);
            let cut = rng.random_range(0..lines[at].len());
            lines[at].truncate(cut);
            "truncated row"
        }
        6 => {
            let at = pick(rng, &lines);
            lines[at].push_str(",extra");
            "extra field"
        }
        7 => {
            lines.truncate(rng.random_range(0..2));
            "header only or empty"
        }
        8 => {
            lines[0] =
                ["", "t,id,x", "time,id,x,y", "t,id,x,y,y", "T,ID,X,Y", "t;id;x;y"][rng.random_range(0..6)].into();
            "bad header"
        }
        9 => {
            let at = pick(rng, &lines);
            set_field(&mut lines[at], 1, "");
            "empty id"
        }
        10 => {
            // the same id with two kinds
            let at = lines.len() - 1;
            set_field(&mut lines[at], 2, "referee");
            "kind changes"
        }
        11 => {
            // random bytes in the middle of a row (not always UTF-8)
            let at = pick(rng, &lines);
            let mut bytes = lines.join("\n").into_bytes();
            let start = lines[..at].iter().map(|l| l.len() + 1).sum::<usize>();
            for b in bytes.iter_mut().skip(start).take(rng.random_range(1..8)) {
                *b = rng.random();
            }
            return (bytes, "random bytes");
        }
        12 => {
            // a single sample, in a window that may or may not hold it
            lines.truncate(2);
            "single sample"
        }
        13 => {
            for l in lines.iter_mut() {
                l.push('\r');
            }
            lines.insert(2.min(lines.len()), String::new());
            "CRLF and blank lines (valid)"
        }
        14 => {
            // positions far off Q, still finite and within the limit
            let at = pick(rng, &lines);
            set_field(&mut lines[at], 3, "999999");
            "far off Q (valid)"
        }
        _ => "valid",
    };
    (lines.join("\n").into_bytes(), label)
}

fn check_file(path: &Path, name: &str, window_start: f64) -> Result<(), String> {
    match Recording::read(path, name) {
        Err(e) => {
            // a refusal names the file, a line and a column
            let text = e.to_string();
            let named = e.file == name && e.line >= 1 && !e.column.is_empty() && e.column != "-";
            if !named || !text.starts_with(&format!("{name}, line {}, column {}: ", e.line, e.column)) {
                return Err(format!("refusal without file, line and column: {text:?}"));
            }
            Err(text)
        }
        Ok(r) => {
            let params = TargetParams { motion: TargetMotion::Recorded, w_max: 5.0, ..Default::default() };
            match Replay::new(Arc::new(r), None, window_start, 30, 0.5, Vec2::new(52.5, 34.0), 1.0) {
                Err(e) => {
                    if e.line < 1 || e.column != "t" || e.file != name {
                        return Err(format!("empty window refusal badly named: {e}"));
                    }
                    Err(e.to_string())
                }
                Ok(replay) => {
                    let mut set = replay.initial(&AREA, params, 30);
                    for k in 1..=30 {
                        replay.place(&mut set, k, &AREA, 5.0);
                        for (q, p) in set.positions.iter().enumerate() {
                            if !(p.x.is_finite() && p.y.is_finite()) || (set.present[q] && !AREA.contains(p)) {
                                return Err(format!("bad position {p:?} at k = {k}"));
                            }
                        }
                    }
                    let _ = replay.auto_w_max(30, &AREA);
                    Ok(())
                }
            }
        }
    }
}

/// A scratch directory for one test, removed when dropped (pass or fail).
fn scratch(name: &str) -> tempfile::TempDir {
    tempfile::Builder::new().prefix(&format!("swarmtrack-recorded-{name}-")).tempdir().expect("scratch directory")
}

#[test]
fn thousands_of_malformed_files_are_refused_by_line_and_column_and_none_panics() {
    let guard = scratch("fuzz");
    let dir = guard.path();
    let mut rng = ChaCha8Rng::seed_from_u64(2417);
    let (mut refused, mut accepted) = (0, 0);
    let mut labels = std::collections::BTreeMap::<&str, [usize; 2]>::new();
    for c in 0..2400 {
        let (bytes, label) = variant(c, &mut rng);
        let gz = c % 5 == 0;
        let path = dir.join(format!("case-{c}.csv{}", if gz { ".gz" } else { "" }));
        let mut file = std::fs::File::create(&path).expect("create");
        if gz {
            let mut enc = flate2::write::GzEncoder::new(Vec::new(), flate2::Compression::fast());
            enc.write_all(&bytes).expect("compress");
            file.write_all(&enc.finish().expect("compress")).expect("write");
        } else {
            file.write_all(&bytes).expect("write");
        }
        drop(file);
        let name = format!("case-{c}.csv");
        // half the windows start before the data, some after it
        let start = [99.0, 100.0, 100.5, 150.0][rng.random_range(0..4)];
        let outcome = std::panic::catch_unwind(|| check_file(&path, &name, start));
        let entry = labels.entry(label).or_default();
        match outcome {
            Err(_) => panic!("case {c} ({label}) panicked"),
            Ok(Ok(())) => {
                accepted += 1;
                entry[0] += 1;
            }
            Ok(Err(e)) if e.starts_with(&name) => {
                refused += 1;
                entry[1] += 1;
            }
            Ok(Err(e)) => panic!("case {c} ({label}): {e}"),
        }
    }
    eprintln!("{refused} refused, {accepted} accepted; by kind [accepted, refused]: {labels:?}");
    assert_eq!(refused + accepted, 2400);
    // every malformed kind is refused at least once, and the valid ones pass
    for (label, [ok, no]) in &labels {
        if label.ends_with("(valid)") || *label == "valid" {
            assert!(*ok > 0, "{label}: none accepted");
        } else if *label != "single sample" && *label != "random bytes" && *label != "truncated row" {
            assert!(*no > 0, "{label}: none refused");
        }
    }
    assert!(refused > 1000, "{refused}");
}

#[test]
fn a_million_ids_load_and_an_empty_window_is_refused() {
    let guard = scratch("ids");
    let dir = guard.path();
    let path = dir.join("ids.csv");
    let mut text = String::from("t,id,x,y\n");
    for i in 0..1_000_000 {
        text.push_str(&format!("{}.0,obj{i},1.0,2.0\n", i % 7));
    }
    std::fs::write(&path, &text).expect("write");
    let r = Recording::read(&path, "ids.csv").expect("a million ids is a valid file");
    assert_eq!(r.ids.len(), 1_000_000);
    let r = Arc::new(r);
    let e = Replay::new(Arc::clone(&r), None, 50.0, 10, 1.0, Vec2::zeros(), 1.0).unwrap_err();
    assert_eq!((e.file.as_str(), e.line, e.column.as_str()), ("ids.csv", 2, "t"));
    let replay = Replay::new(r, None, 0.0, 2, 1.0, Vec2::zeros(), 0.0).expect("window with rows");
    assert_eq!(replay.len(), 1_000_000 * 3 / 7 + 1);
    // a broken gzip stream is refused as a whole file
    let gz = dir.join("broken.csv.gz");
    std::fs::write(&gz, [0x1f, 0x8b, 8, 0, 1, 2, 3]).expect("write");
    let e = Recording::read(&gz, "broken.csv.gz").unwrap_err();
    assert!(e.to_string().starts_with("broken.csv.gz, line 0, column -: not a readable gzip stream"), "{e}");
}
