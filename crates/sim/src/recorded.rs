//! Recorded target motion: trajectories read from a CSV file (plain or
//! gzip-compressed) and replayed as the targets of a simulation.
//!
//! The file has a header naming its columns, in any order: `t` (seconds),
//! `id` (any non-empty text without a comma), `x`, `y` (metres, east and
//! north before `[targets] offset` is added) and optionally `kind` (text;
//! `[targets] kinds` picks which kinds become targets). Other columns are
//! ignored. Every row has as many fields as the header; blank lines are
//! skipped. The times of one id must increase strictly down the file
//! (rows of different ids may interleave). A value must be finite, a
//! position at most [`MAX_COORDINATE`] m from the origin in each axis and a
//! time at most [`MAX_TIME`] s in magnitude; anything else is refused with
//! the file, the line (1 = the header) and the column.
//!
//! Replay: step `k` is at time `start + k dt`. A target's position there is
//! interpolated linearly between the samples around it; it exists from its
//! first sample to its last, through gaps of at most `max_gap` seconds, and
//! is absent in a longer gap and while its position lies outside `Q`. Each
//! id of a chosen kind with a sample in the run's window (widened by
//! `max_gap` either side) is one target slot, in order of first appearance
//! in the file.
//!
//! A synthetic twin (`synthetic_twin = true`) keeps the recording's slots,
//! presence and appearances and moves the targets present by (2.14).
//!
//! `w_max = "auto"`: the 99th percentile of the per-step speeds
//! `|p(t + dt) - p(t)| / dt` of every slot present at both ends of a step
//! of the run (the same steps the simulation takes), rounded up to a
//! centimetre per second. At `dt = 1` s it is insensitive to the 10 Hz
//! tracking jitter that inflates frame-to-frame speeds.

use std::collections::HashMap;
use std::io::Read;
use std::path::Path;
use std::sync::{Arc, Mutex, OnceLock};
use swarmtrack_core::error::ConfigError;
use swarmtrack_core::{Area, TargetSet, Vec2};

/// The largest coordinate accepted, in metres (1,000 km).
pub const MAX_COORDINATE: f64 = 1e6;
/// The largest time accepted, in seconds (about 31.7 years).
pub const MAX_TIME: f64 = 1e9;
/// The share of per-step speeds at or below `w_max = "auto"`.
pub const AUTO_PERCENTILE: f64 = 0.99;

/// A refused recording: the file, the line (1 = the header; 0 when the
/// problem is the file as a whole) and the column.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct RecordingError {
    /// The file as the scenario names it.
    pub file: String,
    /// Line number, from 1 at the header.
    pub line: usize,
    /// Column name.
    pub column: String,
    /// What is wrong.
    pub message: String,
}

impl std::fmt::Display for RecordingError {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(f, "{}, line {}, column {}: {}", self.file, self.line, self.column, self.message)
    }
}

impl std::error::Error for RecordingError {}

impl From<RecordingError> for ConfigError {
    fn from(e: RecordingError) -> Self {
        ConfigError::new("targets.file", e.to_string())
    }
}

/// One sample of one object.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Sample {
    /// Time, s.
    pub t: f64,
    /// Position as recorded, m.
    pub p: Vec2,
}

/// Every object of a recording, in order of first appearance.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct Recording {
    /// The file as named by the scenario (for messages).
    pub file: String,
    /// Each object's id.
    pub ids: Vec<String>,
    /// Each object's kind (empty without a `kind` column).
    pub kinds: Vec<String>,
    /// Each object's samples, times strictly increasing.
    pub samples: Vec<Vec<Sample>>,
    /// The line of each object's first row (for messages).
    pub first_line: Vec<usize>,
    /// Number of data rows.
    pub rows: usize,
}

struct Columns {
    t: usize,
    id: usize,
    x: usize,
    y: usize,
    kind: Option<usize>,
    count: usize,
}

impl Recording {
    /// Parses the text of a recording. `file` names it in errors.
    ///
    /// # Errors
    /// A [`RecordingError`] naming the line and column of the first
    /// problem (module docs).
    pub fn parse(file: &str, bytes: &[u8]) -> Result<Self, RecordingError> {
        let err = |line: usize, column: &str, message: String| RecordingError {
            file: file.to_string(),
            line,
            column: column.to_string(),
            message,
        };
        let mut lines =
            bytes.split(|b| *b == b'\n').enumerate().map(|(i, l)| (i + 1, l.strip_suffix(b"\r").unwrap_or(l)));
        // the column of a bad byte: the field it is in (by name once the
        // header is known, else `#1`, `#2`, ...)
        let utf8 = |no: usize, line: &[u8], e: std::str::Utf8Error, names: Option<&[&str]>| {
            let field = line[..e.valid_up_to()].iter().filter(|b| **b == b',').count();
            let column = names.and_then(|n| n.get(field).map(|s| s.to_string())).unwrap_or(format!("#{}", field + 1));
            err(no, &column, format!("not UTF-8 text (byte {} of the line)", e.valid_up_to() + 1))
        };
        let (header_no, header) = loop {
            match lines.next() {
                None => return Err(err(1, "t", "empty file: no header line `t,id,x,y`".into())),
                Some((no, l)) if l.iter().all(u8::is_ascii_whitespace) => {
                    if no > 1 {
                        continue;
                    }
                    return Err(err(1, "t", "the first line must be the header `t,id,x,y` (optionally `kind`)".into()));
                }
                Some((no, l)) => break (no, std::str::from_utf8(l).map_err(|e| utf8(no, l, e, None))?),
            }
        };
        let names: Vec<&str> = header.split(',').map(str::trim).collect();
        let find = |name: &str| -> Result<Option<usize>, RecordingError> {
            let mut at = names.iter().enumerate().filter(|(_, n)| **n == name).map(|(i, _)| i);
            let first = at.next();
            if at.next().is_some() {
                return Err(err(header_no, name, "named twice in the header".into()));
            }
            Ok(first)
        };
        let need = |name: &str| -> Result<usize, RecordingError> {
            find(name)?.ok_or_else(|| err(header_no, name, format!("missing from the header `{}`", header.trim())))
        };
        let cols = Columns {
            t: need("t")?,
            id: need("id")?,
            x: need("x")?,
            y: need("y")?,
            kind: find("kind")?,
            count: names.len(),
        };
        let mut rec = Recording { file: file.to_string(), ..Self::default() };
        let mut slot_of: HashMap<String, usize> = HashMap::new();
        let mut fields: Vec<&str> = Vec::with_capacity(cols.count);
        for (no, raw) in lines {
            if raw.iter().all(u8::is_ascii_whitespace) {
                continue;
            }
            let line = std::str::from_utf8(raw).map_err(|e| utf8(no, raw, e, Some(&names)))?;
            fields.clear();
            fields.extend(line.split(',').map(str::trim));
            if fields.len() != cols.count {
                // the first column missing, or the first one too many
                let column = names.get(fields.len()).map_or_else(|| format!("#{}", cols.count + 1), |n| n.to_string());
                let column = if column.is_empty() { format!("#{}", fields.len() + 1) } else { column };
                return Err(err(no, &column, format!("{} fields where the header has {}", fields.len(), cols.count)));
            }
            let number = |c: usize, name: &str, limit: f64| -> Result<f64, RecordingError> {
                let v: f64 = fields[c]
                    .parse()
                    .map_err(|_| err(no, name, format!("`{}` is not a number", shorten(fields[c]))))?;
                if !v.is_finite() {
                    return Err(err(no, name, format!("must be finite, got {v}")));
                }
                if v.abs() > limit {
                    return Err(err(no, name, format!("{v} is beyond {limit:e} in magnitude")));
                }
                Ok(v)
            };
            let t = number(cols.t, "t", MAX_TIME)?;
            let x = number(cols.x, "x", MAX_COORDINATE)?;
            let y = number(cols.y, "y", MAX_COORDINATE)?;
            let id = fields[cols.id];
            if id.is_empty() {
                return Err(err(no, "id", "is empty".into()));
            }
            let kind = cols.kind.map_or("", |c| fields[c]);
            let slot = match slot_of.get(id) {
                Some(&s) => s,
                None => {
                    let s = rec.ids.len();
                    slot_of.insert(id.to_string(), s);
                    rec.ids.push(id.to_string());
                    rec.kinds.push(kind.to_string());
                    rec.samples.push(Vec::new());
                    rec.first_line.push(no);
                    s
                }
            };
            if rec.kinds[slot] != kind {
                return Err(err(
                    no,
                    "kind",
                    format!(
                        "id {} was `{}` on line {}, here `{}`",
                        shorten(id),
                        rec.kinds[slot],
                        rec.first_line[slot],
                        shorten(kind)
                    ),
                ));
            }
            if let Some(last) = rec.samples[slot].last()
                && t <= last.t
            {
                return Err(err(
                    no,
                    "t",
                    format!("{t} does not follow id {}'s previous time {} (times must increase)", shorten(id), last.t),
                ));
            }
            rec.samples[slot].push(Sample { t, p: Vec2::new(x, y) });
            rec.rows += 1;
        }
        if rec.rows == 0 {
            return Err(err(header_no, "t", "no data rows after the header".into()));
        }
        Ok(rec)
    }

    /// Reads and parses `path` (gzip when it ends in `.gz` or starts with
    /// the gzip magic bytes); `name` is how errors name it.
    ///
    /// # Errors
    /// A [`RecordingError`] for an unreadable file, a broken gzip stream or
    /// a malformed recording.
    pub fn read(path: &Path, name: &str) -> Result<Self, RecordingError> {
        let fail = |message: String| RecordingError { file: name.to_string(), line: 0, column: "-".into(), message };
        let raw = std::fs::read(path).map_err(|e| fail(format!("cannot read: {e}")))?;
        let gz = raw.starts_with(&[0x1f, 0x8b]) || path.extension().is_some_and(|e| e == "gz");
        if gz {
            let mut out = Vec::new();
            flate2::read::MultiGzDecoder::new(&raw[..])
                .read_to_end(&mut out)
                .map_err(|e| fail(format!("not a readable gzip stream: {e}")))?;
            Self::parse(name, &out)
        } else {
            Self::parse(name, &raw)
        }
    }

    /// [`Recording::read`] once per file and process: studies that replay
    /// many windows of one file parse it once.
    ///
    /// # Errors
    /// As [`Recording::read`].
    pub fn read_cached(path: &Path, name: &str) -> Result<Arc<Self>, RecordingError> {
        static CACHE: OnceLock<Mutex<HashMap<std::path::PathBuf, Arc<Recording>>>> = OnceLock::new();
        let cache = CACHE.get_or_init(|| Mutex::new(HashMap::new()));
        let key = path.canonicalize().unwrap_or_else(|_| path.to_path_buf());
        if let Some(r) = cache.lock().ok().and_then(|c| c.get(&key).cloned()) {
            return Ok(r);
        }
        let r = Arc::new(Self::read(path, name)?);
        if let Ok(mut c) = cache.lock() {
            c.insert(key, Arc::clone(&r));
        }
        Ok(r)
    }
}

/// Whether an object of `kind` is one of the chosen `kinds` (all when none
/// are named).
fn chosen(kinds: Option<&[String]>, kind: &str) -> bool {
    kinds.is_none_or(|k| k.iter().any(|k| k == kind))
}

/// The chosen kinds, as a message names them.
fn kinds_named(kinds: Option<&[String]>) -> String {
    kinds.map_or_else(|| "any kind".to_string(), |k| format!("kinds {k:?}"))
}

fn shorten(s: &str) -> String {
    if s.chars().count() > 40 { format!("{}...", s.chars().take(40).collect::<String>()) } else { s.to_string() }
}

/// Where a target is at time `t`: interpolated between the samples around
/// it, `None` before the first, after the last, or in a gap longer than
/// `max_gap`.
pub fn position_at(samples: &[Sample], t: f64, max_gap: f64) -> Option<Vec2> {
    const EPS: f64 = 1e-9;
    let (first, last) = (samples.first()?, samples.last()?);
    if t < first.t - EPS || t > last.t + EPS {
        return None;
    }
    // the first sample at or after t
    let j = samples.partition_point(|s| s.t < t - EPS);
    let b = samples.get(j)?;
    if (b.t - t).abs() <= EPS {
        return Some(b.p);
    }
    let a = samples.get(j.checked_sub(1)?)?;
    if b.t - a.t > max_gap + EPS {
        return None;
    }
    let f = (t - a.t) / (b.t - a.t);
    Some(a.p + (b.p - a.p) * f)
}

/// A recording cut to one run: the slots that appear in its window, and
/// how to place them at each step.
#[derive(Debug, Clone)]
pub struct Replay {
    recording: Arc<Recording>,
    /// For each target slot, the object of the recording it replays.
    pub objects: Vec<usize>,
    /// Time of step 0, s.
    pub start: f64,
    /// Step length, s.
    pub dt: f64,
    /// Added to every recorded position.
    pub offset: Vec2,
    /// The longest gap bridged, s.
    pub max_gap: f64,
}

impl Replay {
    /// The slots of `recording` for a run of `steps` steps of `dt` from
    /// `start`, of the given kinds (all when `None`).
    ///
    /// # Errors
    /// A [`RecordingError`] when no row of those kinds lies in the window.
    pub fn new(
        recording: Arc<Recording>,
        kinds: Option<&[String]>,
        start: f64,
        steps: usize,
        dt: f64,
        offset: Vec2,
        max_gap: f64,
    ) -> Result<Self, RecordingError> {
        let end = start + steps as f64 * dt;
        let objects: Vec<usize> = (0..recording.ids.len())
            .filter(|&o| chosen(kinds, &recording.kinds[o]))
            .filter(|&o| {
                let s = &recording.samples[o];
                let lo = s.partition_point(|x| x.t < start - max_gap);
                s.get(lo).is_some_and(|x| x.t <= end + max_gap)
            })
            .collect();
        if objects.is_empty() {
            let which = kinds_named(kinds);
            return Err(RecordingError {
                file: recording.file.clone(),
                line: 2,
                column: "t".into(),
                message: format!(
                    "no row of {which} has t in the run's window [{start}, {end}] s (lines 2 to {})",
                    recording.rows + 1
                ),
            });
        }
        Ok(Self { recording, objects, start, dt, offset, max_gap })
    }

    /// Number of target slots.
    pub fn len(&self) -> usize {
        self.objects.len()
    }

    /// Whether there are no slots (never, once built).
    pub fn is_empty(&self) -> bool {
        self.objects.is_empty()
    }

    /// The recorded id of each slot.
    pub fn ids(&self) -> Vec<String> {
        (0..self.len()).map(|q| self.id(q).to_string()).collect()
    }

    /// The recorded id of slot `q`.
    pub fn id(&self, q: usize) -> &str {
        &self.recording.ids[self.objects[q]]
    }

    /// Slot `q`'s position at step `k`, if it exists there and lies in `area`.
    pub fn at(&self, q: usize, k: usize, area: &Area) -> Option<Vec2> {
        let t = self.start + k as f64 * self.dt;
        let p = position_at(&self.recording.samples[self.objects[q]], t, self.max_gap)? + self.offset;
        area.contains(&p).then_some(p)
    }

    /// The targets of step `k`: every slot placed (an absent one keeps its
    /// last position, or its first for one not yet seen), with its velocity
    /// over the last step. Returns how many present targets moved more than
    /// `w_max dt` since step `k - 1` (both ends present).
    pub fn place(&self, targets: &mut TargetSet, k: usize, area: &Area, w_max: f64) -> usize {
        let mut over = 0;
        for q in 0..self.len() {
            let was = targets.present[q];
            match self.at(q, k, area) {
                Some(p) => {
                    if was && k > 0 {
                        let moved = p - targets.positions[q];
                        targets.velocities[q] = moved / self.dt;
                        over += usize::from(moved.norm() > w_max * self.dt * (1.0 + 1e-9));
                    } else {
                        targets.velocities[q] = Vec2::zeros();
                    }
                    targets.positions[q] = p;
                    targets.present[q] = true;
                }
                None => {
                    targets.present[q] = false;
                    targets.velocities[q] = Vec2::zeros();
                }
            }
        }
        targets.started = true;
        over
    }

    /// The synthetic twin's step `k` (`[targets] synthetic_twin`): the
    /// targets have moved by the random walk; a slot the recording has at
    /// `k` but not before appears at its recorded position, one it has not
    /// at `k` is absent.
    pub fn place_twin(&self, targets: &mut TargetSet, k: usize, area: &Area) {
        for q in 0..self.len() {
            let was = targets.present[q];
            match self.at(q, k, area) {
                Some(p) => {
                    if !was {
                        targets.positions[q] = p;
                        targets.velocities[q] = Vec2::zeros();
                    }
                    targets.present[q] = true;
                }
                None => targets.present[q] = false,
            }
        }
    }

    /// The first targets: every slot at its first in-`Q` position of the
    /// run (the centre of `area` for one never in it) and present as at
    /// step 0.
    pub fn initial(&self, area: &Area, params: swarmtrack_core::TargetParams, steps: usize) -> TargetSet {
        // each slot's first step in Q and its position there
        let first: Vec<Option<(usize, Vec2)>> =
            (0..self.len()).map(|q| (0..=steps).find_map(|k| self.at(q, k, area).map(|p| (k, p)))).collect();
        let centre = area.centre();
        let mut set = TargetSet::new(first.iter().map(|f| f.map_or(centre, |(_, p)| p)).collect(), params);
        set.present = first.iter().map(|f| matches!(f, Some((0, _)))).collect();
        set
    }

    /// `w_max = "auto"` (module docs) over the run's `steps` steps; `None`
    /// when no slot is present at both ends of any step.
    pub fn auto_w_max(&self, steps: usize, area: &Area) -> Option<f64> {
        let mut speeds = Vec::new();
        for q in 0..self.len() {
            let mut last = self.at(q, 0, area);
            for k in 1..=steps {
                let now = self.at(q, k, area);
                if let (Some(a), Some(b)) = (last, now) {
                    speeds.push((b - a).norm() / self.dt);
                }
                last = now;
            }
        }
        if speeds.is_empty() {
            return None;
        }
        speeds.sort_by(f64::total_cmp);
        let i = ((AUTO_PERCENTILE * speeds.len() as f64).ceil() as usize).clamp(1, speeds.len()) - 1;
        Some((speeds[i] * 100.0).ceil() / 100.0)
    }
}

/// The scenario a simulation runs, with its recording: for recorded
/// motion, the file read (once per process), the window cut, `start` set
/// to the time used and `w_max = "auto"` replaced by its value; other
/// scenarios unchanged and no replay.
///
/// # Errors
/// A [`ConfigError`] naming `targets.file` (with the file, line and
/// column), `targets.count` (more slots than a scenario may have) or
/// `targets.w_max` (`"auto"` with no step to measure).
pub fn resolve(s: &crate::Scenario) -> Result<(crate::Scenario, Option<Replay>), ConfigError> {
    if !s.targets.recorded() {
        return Ok((s.clone(), None));
    }
    let t = &s.targets;
    let file = t.file.as_deref().ok_or_else(|| ConfigError::new("targets.file", "is missing"))?;
    let recording = Recording::read_cached(Path::new(file), file)?;
    let kinds = t.kinds.as_deref();
    let start = match t.start {
        Some(start) => start,
        None => (0..recording.ids.len())
            .filter(|&o| chosen(kinds, &recording.kinds[o]))
            .filter_map(|o| recording.samples[o].first().map(|x| x.t))
            .fold(f64::INFINITY, f64::min),
    };
    if !start.is_finite() {
        let which = kinds_named(kinds);
        return Err(RecordingError {
            file: file.to_string(),
            line: 2,
            column: "kind".into(),
            message: format!("no row of {which} (lines 2 to {})", recording.rows + 1),
        }
        .into());
    }
    let offset = Vec2::new(t.offset[0], t.offset[1]);
    let replay = Replay::new(recording, kinds, start, s.steps, s.tracking.dt, offset, t.max_gap)?;
    if replay.len() > crate::scenario::MAX_TARGETS {
        return Err(ConfigError::new(
            "targets.count",
            format!("the window has {} targets, more than {}", replay.len(), crate::scenario::MAX_TARGETS),
        ));
    }
    let mut resolved = s.clone();
    resolved.targets.start = Some(start);
    if t.w_max == crate::scenario::SpeedBound::Auto {
        let w = replay.auto_w_max(s.steps, &s.area).ok_or_else(|| {
            ConfigError::new("targets.w_max", "\"auto\": no target is present at both ends of any step of the run")
        })?;
        resolved.targets.w_max = crate::scenario::SpeedBound::Value(w);
    }
    Ok((resolved, Some(replay)))
}

#[cfg(test)]
mod tests {
    use super::*;

    fn rec(text: &str) -> Result<Recording, RecordingError> {
        Recording::parse("f.csv", text.as_bytes())
    }

    #[test]
    fn parses_and_interpolates() {
        let r = rec("t,id,kind,x,y\n0,a,player,0,0\n0,b,ball,5,5\n1,a,player,2,4\n3,a,player,2,4\n").unwrap();
        assert_eq!(r.ids, ["a", "b"]);
        assert_eq!(r.rows, 4);
        let a = &r.samples[0];
        assert_eq!(position_at(a, 0.5, 1.0), Some(Vec2::new(1.0, 2.0)));
        assert_eq!(position_at(a, 1.0, 1.0), Some(Vec2::new(2.0, 4.0)));
        // the gap 1 s -> 3 s is longer than max_gap
        assert_eq!(position_at(a, 2.0, 1.0), None);
        assert_eq!(position_at(a, 2.0, 2.0), Some(Vec2::new(2.0, 4.0)));
        assert_eq!(position_at(a, -0.1, 1.0), None);
        assert_eq!(position_at(a, 3.1, 1.0), None);
    }

    #[test]
    fn refusals_name_line_and_column() {
        let cases = [
            ("t,id,x\n0,a,1\n", 1, "y"),
            ("t,id,x,y\n0,a,1\n", 2, "y"),
            ("t,id,x,y\n0,a,1,NaN\n", 2, "y"),
            ("t,id,x,y\n0,a,1,2\n0,a,1,2\n", 3, "t"),
            ("t,id,x,y\n1,a,1,2\n0.5,a,1,2\n", 3, "t"),
            ("t,id,x,y\n0,,1,2\n", 2, "id"),
            ("t,id,x,y\n0,a,1e300,2\n", 2, "x"),
            ("t,id,x,y\n", 1, "t"),
            ("t,t,id,x,y\n", 1, "t"),
            ("t,id,kind,x,y\n0,a,p,1,2\n1,a,q,1,2\n", 3, "kind"),
        ];
        for (text, line, column) in cases {
            let e = rec(text).unwrap_err();
            assert_eq!((e.line, e.column.as_str()), (line, column), "{text:?}: {e}");
            assert!(e.to_string().starts_with("f.csv, line "), "{e}");
        }
    }

    #[test]
    fn replay_places_and_counts_breaches() {
        let r = Arc::new(rec("t,id,x,y\n0,a,10,10\n1,a,11,10\n2,a,20,10\n1,b,50,50\n2,b,200,50\n").unwrap());
        let area = Area { e_min: 0.0, e_max: 100.0, n_min: 0.0, n_max: 100.0 };
        let replay = Replay::new(r, None, 0.0, 2, 1.0, Vec2::zeros(), 1.0).unwrap();
        let params =
            swarmtrack_core::TargetParams { motion: swarmtrack_core::TargetMotion::Recorded, ..Default::default() };
        let mut set = replay.initial(&area, params, 2);
        assert_eq!(set.present, [true, false]);
        assert_eq!(set.positions[1], Vec2::new(50.0, 50.0));
        assert_eq!(replay.place(&mut set, 1, &area, 5.0), 0);
        assert_eq!(set.present, [true, true]);
        // a moves 9 m in a step, b leaves Q
        assert_eq!(replay.place(&mut set, 2, &area, 5.0), 1);
        assert_eq!(set.present, [true, false]);
        assert_eq!(replay.auto_w_max(2, &area), Some(9.0));
        let empty = Replay::new(replay.recording.clone(), Some(&["ball".to_string()]), 0.0, 2, 1.0, Vec2::zeros(), 1.0);
        assert_eq!(empty.unwrap_err().column, "t");
    }
}
