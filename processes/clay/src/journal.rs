//! The clay's state on disk, so that a clay process killed mid-sculpt resumes where it was and
//! no applied step is lost: a snapshot (the session file) now and then, and between snapshots
//! a journal of the steps — each step's two hand poses and observed fingers, written *before*
//! the step is applied. Resuming loads the snapshot and replays the journal's later steps
//! through the same code (either clay's step is deterministic), so the resumed clay equals
//! the clay that was never interrupted.
//!
//! Records are length-prefixed and checksummed: a record torn by the kill is ignored (its step
//! was never applied). Each record carries its step number and the snapshot its own, so a kill
//! between writing a snapshot and starting the next journal never applies a step twice.

use crate::guard::observed_tools;
use crate::tools::{hand_tools, ToolKind};
use crate::{ClayError, Workpiece};
use handclay_geometry::hand::shape::{self, Shape, N_SHAPE};
use handclay_geometry::hand::{HandModel, HandPose};
use std::io::Write;
use std::path::{Path, PathBuf};

pub const SNAPSHOT: &str = "clay.snapshot";
pub const JOURNAL: &str = "clay.journal";
/// Steps between snapshots (a snapshot of the default surface clay is ~1 MB of JSON, ~10 ms;
/// of the volumetric clay ~7 MB of binary).
pub const SNAPSHOT_EVERY: u64 = 300;

const N: usize = handclay_geometry::hand::N_DOF;
const S: usize = N_SHAPE;
/// u64 step, 2 × 31 f64 poses, u32 observed × 2, u8 kind, 31 f64 shape, f64 wheel turn,
/// u64 × 2 the poses' sequences, u64 the capture time.
const BODY: usize = 8 + 16 * N + 8 + 1 + 8 * S + 8 + 24;

/// One journaled step: the two poses the tools came from (DOF order), their fingers seen,
/// the tool kind (0 fingers, 1 palm), the wheel's turn, and the hand's shape the tools are built with (relative
/// to the clay's hand file: the fit's online calibration; zeros = the file's hand).
#[derive(Clone, Debug, PartialEq)]
pub struct Step {
    pub prev: [f64; N],
    pub cur: [f64; N],
    pub observed_prev: u32,
    pub observed_cur: u32,
    pub kind: u8,
    pub shape: [f64; S],
    /// The potter's wheel's turn in this step (degrees; the rate may change while the rig
    /// runs, `handclay clay set`).
    pub wheel_deg: f64,
    /// The two poses' frame sequences and the second's capture time: a clay restarted
    /// mid-step says again which step it last made (its message may not have gone out).
    pub sequence: [u64; 2],
    pub capture_ns: u64,
}

/// The hands steps are built with: the clay's hand file, changed by each step's shape (the
/// model rebuilt only when the shape changes).
#[derive(Clone, Debug)]
pub struct Hands {
    base: HandModel,
    model: HandModel,
    shape: [f64; S],
}

impl Hands {
    pub fn new(base: HandModel) -> Self {
        Hands {
            model: base.clone(),
            base,
            shape: [0.0; S],
        }
    }

    /// The hand of `shape`.
    pub fn get(&mut self, shape: &[f64; S]) -> Result<&HandModel, ClayError> {
        if *shape != self.shape {
            let s = Shape(*shape);
            if !s.is_finite() {
                return Err(ClayError::BadTool {
                    index: 0,
                    msg: "the hand's shape is not finite".into(),
                });
            }
            self.model = self.base.with_spec(shape::apply(&self.base.spec, &s));
            self.shape = *shape;
        }
        Ok(&self.model)
    }
}

/// `Step::kind`: the finger tools, or the palm as a spatula.
pub const KIND_FINGERS: u8 = 0;
pub const KIND_PALM: u8 = 1;

/// Applies a step: the tools of its two poses, those of fingers unseen in either left out;
/// what it changed ([`Workpiece::step`]).
pub fn apply_step(hands: &mut Hands, clay: &mut Workpiece, s: &Step) -> Result<usize, ClayError> {
    let kind = if s.kind == KIND_PALM {
        ToolKind::Palm
    } else {
        ToolKind::Fingers
    };
    let cfg = clay.config().tools.clone();
    let model = hands.get(&s.shape)?;
    clay.set_wheel_deg_per_step(s.wheel_deg);
    let p = hand_tools(model, &HandPose { dof: s.prev }, kind, &cfg)?;
    let c = hand_tools(model, &HandPose { dof: s.cur }, kind, &cfg)?;
    let (p, c) = observed_tools(kind, &p, &c, s.observed_prev, s.observed_cur);
    clay.step(&p, &c)
}

pub struct Journal {
    dir: PathBuf,
    file: std::fs::File,
    /// Steps applied so far (the next step's number is this + 1).
    pub steps: u64,
    snapshot_step: u64,
}

/// What opening a journal found.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct Resumed {
    /// Step number of the snapshot loaded (None: none on disk).
    pub snapshot_step: Option<u64>,
    /// Journal steps replayed on top of it.
    pub replayed: u64,
    /// A torn record at the journal's end was dropped (the kill hit mid-write).
    pub torn_tail: bool,
    /// The last step replayed from the journal: the step the killed clay was making or had
    /// just made, whose message may never have gone out.
    pub last: Option<Step>,
}

fn fnv(bytes: &[u8]) -> u64 {
    bytes.iter().fold(0xcbf29ce484222325u64, |h, b| {
        (h ^ *b as u64).wrapping_mul(0x100000001b3)
    })
}

fn encode(step_no: u64, s: &Step) -> Vec<u8> {
    let mut b = Vec::with_capacity(8 + BODY + 8);
    b.extend_from_slice(&(BODY as u64).to_le_bytes());
    b.extend_from_slice(&step_no.to_le_bytes());
    for v in s.prev.iter().chain(&s.cur) {
        b.extend_from_slice(&v.to_le_bytes());
    }
    b.extend_from_slice(&s.observed_prev.to_le_bytes());
    b.extend_from_slice(&s.observed_cur.to_le_bytes());
    b.push(s.kind);
    for v in &s.shape {
        b.extend_from_slice(&v.to_le_bytes());
    }
    b.extend_from_slice(&s.wheel_deg.to_le_bytes());
    for v in [s.sequence[0], s.sequence[1], s.capture_ns] {
        b.extend_from_slice(&v.to_le_bytes());
    }
    let sum = fnv(&b[8..]);
    b.extend_from_slice(&sum.to_le_bytes());
    b
}

/// The journal's whole records in order (stops at the first torn or damaged one).
fn decode_all(bytes: &[u8]) -> (Vec<(u64, Step)>, bool) {
    let mut out = Vec::new();
    let mut at = 0;
    while at < bytes.len() {
        let rec = &bytes[at..];
        if rec.len() < 8 + BODY + 8
            || u64::from_le_bytes(rec[..8].try_into().unwrap()) != BODY as u64
        {
            return (out, true);
        }
        let body = &rec[8..8 + BODY];
        let sum = u64::from_le_bytes(rec[8 + BODY..8 + BODY + 8].try_into().unwrap());
        if fnv(body) != sum {
            return (out, true);
        }
        let f = |i: usize| f64::from_le_bytes(body[8 + 8 * i..16 + 8 * i].try_into().unwrap());
        let u = |o: usize| u32::from_le_bytes(body[o..o + 4].try_into().unwrap());
        let mut s = Step {
            prev: [0.0; N],
            cur: [0.0; N],
            observed_prev: u(8 + 16 * N),
            observed_cur: u(12 + 16 * N),
            kind: body[16 + 16 * N],
            shape: std::array::from_fn(|j| {
                let o = 17 + 16 * N + 8 * j;
                f64::from_le_bytes(body[o..o + 8].try_into().unwrap())
            }),
            wheel_deg: {
                let o = 17 + 16 * N + 8 * S;
                f64::from_le_bytes(body[o..o + 8].try_into().unwrap())
            },
            sequence: [0, 1].map(|j| {
                let o = 25 + 16 * N + 8 * S + 8 * j;
                u64::from_le_bytes(body[o..o + 8].try_into().unwrap())
            }),
            capture_ns: {
                let o = 41 + 16 * N + 8 * S;
                u64::from_le_bytes(body[o..o + 8].try_into().unwrap())
            },
        };
        for i in 0..N {
            s.prev[i] = f(i);
            s.cur[i] = f(N + i);
        }
        out.push((u64::from_le_bytes(body[..8].try_into().unwrap()), s));
        at += 8 + BODY + 8;
    }
    (out, false)
}

impl Journal {
    /// Opens (or starts) the journal in `dir`. With a snapshot or steps on disk, `clay` is
    /// replaced by the snapshot and `apply` replays each later step on it; otherwise `clay` is
    /// kept as it is and becomes the first snapshot.
    pub fn open(
        dir: &Path,
        clay: &mut Workpiece,
        mut apply: impl FnMut(&mut Workpiece, &Step) -> Result<(), ClayError>,
    ) -> Result<(Journal, Resumed), ClayError> {
        std::fs::create_dir_all(dir).map_err(|e| ClayError::io(dir, e))?;
        let snap_path = dir.join(SNAPSHOT);
        let mut resumed = Resumed::default();
        let mut snapshot_step = 0;
        if snap_path.is_file() {
            let bytes = std::fs::read(&snap_path).map_err(|e| ClayError::io(&snap_path, e))?;
            let eol = bytes
                .iter()
                .position(|&c| c == b'\n')
                .unwrap_or(bytes.len());
            snapshot_step = std::str::from_utf8(&bytes[..eol])
                .ok()
                .and_then(|h| h.strip_prefix("step "))
                .and_then(|s| s.parse().ok())
                .ok_or_else(|| ClayError::io(&snap_path, "no 'step N' first line"))?;
            let body = bytes.get(eol + 1..).unwrap_or(&[]);
            let loaded = Workpiece::from_bytes(body, &snap_path.display().to_string())?;
            if loaded.kind() != clay.kind() {
                return Err(ClayError::io(
                    &snap_path,
                    format!(
                        "a {} clay's snapshot, but this clay is {} (the run's [clay] kind changed)",
                        loaded.kind().name(),
                        clay.kind().name()
                    ),
                ));
            }
            *clay = loaded;
            resumed.snapshot_step = Some(snapshot_step);
        }
        let jpath = dir.join(JOURNAL);
        let mut steps = snapshot_step;
        if jpath.is_file() {
            let bytes = std::fs::read(&jpath).map_err(|e| ClayError::io(&jpath, e))?;
            let (records, torn) = decode_all(&bytes);
            resumed.torn_tail = torn;
            for (no, s) in records {
                if no <= steps {
                    // Already in the snapshot; one numbered as the snapshot is the last step
                    // a clay before this one resumed with (below): said again if asked.
                    if no == steps {
                        resumed.last = Some(s);
                    }
                    continue;
                }
                apply(clay, &s)?;
                steps = no;
                resumed.replayed += 1;
                resumed.last = Some(s);
            }
        }
        let mut j = Journal {
            dir: dir.to_path_buf(),
            file: std::fs::File::create(dir.join(format!("{JOURNAL}.new")))
                .map_err(|e| ClayError::io(dir, e))?,
            steps,
            snapshot_step,
        };
        // A clean start point: the state so far as a snapshot, a journal after it holding
        // only the last step replayed (already in the snapshot), so that a clay killed again
        // before it said that step again still can.
        j.snapshot(clay)?;
        if let Some(last) = &resumed.last {
            j.file
                .write_all(&encode(j.steps, last))
                .map_err(|e| ClayError::io(&j.dir.join(JOURNAL), e))?;
        }
        Ok((j, resumed))
    }

    /// Writes the step to disk before it is applied (call, then apply).
    pub fn record(&mut self, s: &Step) -> Result<(), ClayError> {
        self.steps += 1;
        self.file
            .write_all(&encode(self.steps, s))
            .map_err(|e| ClayError::io(&self.dir.join(JOURNAL), e))?;
        Ok(())
    }

    /// After a step was applied (and its message sent: a snapshot taken before would leave
    /// a step killed in between with no journal record to say it again): a snapshot every
    /// [`SNAPSHOT_EVERY`] steps.
    pub fn applied(&mut self, clay: &Workpiece) -> Result<(), ClayError> {
        if self.steps - self.snapshot_step >= SNAPSHOT_EVERY {
            self.snapshot(clay)?;
        }
        Ok(())
    }

    /// The clay as a snapshot (written aside, then renamed: never half a snapshot on disk),
    /// then a fresh journal.
    pub fn snapshot(&mut self, clay: &Workpiece) -> Result<(), ClayError> {
        let tmp = self.dir.join(format!("{SNAPSHOT}.tmp"));
        let mut bytes = format!("step {}\n", self.steps).into_bytes();
        bytes.extend_from_slice(&clay.to_bytes());
        std::fs::write(&tmp, bytes).map_err(|e| ClayError::io(&tmp, e))?;
        std::fs::rename(&tmp, self.dir.join(SNAPSHOT)).map_err(|e| ClayError::io(&tmp, e))?;
        let jnew = self.dir.join(format!("{JOURNAL}.new"));
        self.file = std::fs::File::create(&jnew).map_err(|e| ClayError::io(&jnew, e))?;
        std::fs::rename(&jnew, self.dir.join(JOURNAL)).map_err(|e| ClayError::io(&jnew, e))?;
        self.snapshot_step = self.steps;
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::{ClayConfig, ClayKind};

    /// A pose stream that presses into the default clay and strokes across it.
    fn stream(model: &HandModel, n: usize) -> Vec<Step> {
        let flat = model.flat_pose().dof;
        (0..n)
            .map(|k| {
                let at = |k: usize| {
                    let mut d = flat;
                    // Down into the clay's top (z ≈ −90 mm), then along it (wrist
                    // translation from the hand file's home, mm).
                    d[30] = -60.0 - (k.min(40) as f64);
                    d[28] = -40.0 + 0.9 * k as f64;
                    d[7] = 20.0 + (k % 10) as f64;
                    d
                };
                Step {
                    prev: at(k.saturating_sub(1)),
                    cur: at(k),
                    observed_prev: 0b11111,
                    observed_cur: 0b11111,
                    kind: 0,
                    // The wheel sped up halfway: the journal keeps each step's turn too.
                    wheel_deg: if k >= n / 2 { 1.5 } else { 0.0 },
                    sequence: [k.saturating_sub(1) as u64, k as u64],
                    capture_ns: 1_000 * k as u64,
                    // A calibrated hand halfway: the journal keeps the shape of each step.
                    shape: {
                        let mut s = [0.0; S];
                        if k >= n / 2 {
                            s[0] = 0.05;
                        }
                        s
                    },
                }
            })
            .collect()
    }

    fn apply(model: &HandModel, clay: &mut Workpiece, s: &Step) -> Result<(), ClayError> {
        apply_step(&mut Hands::new(model.clone()), clay, s).map(|_| ())
    }

    fn killed_mid_sculpt_resumes_to_the_uninterrupted_clay(kind: ClayKind) {
        let model = HandModel::default_adult();
        let steps = stream(&model, 90);
        let dir =
            std::env::temp_dir().join(format!("hcjournal{}-{}", std::process::id(), kind.name()));
        let _ = std::fs::remove_dir_all(&dir);
        let fresh = || Workpiece::new(kind, ClayConfig::default()).unwrap();
        // Uninterrupted.
        let mut whole = fresh();
        let mut moved = 0;
        for s in &steps {
            moved += apply_step(&mut Hands::new(model.clone()), &mut whole, s).unwrap();
        }
        assert!(moved > 0, "the stream sculpts");
        // With a journal, "killed" after 55 steps (the object dropped, nothing finished),
        // with a torn record after the last whole one; a snapshot lies at step 50.
        {
            let mut clay = fresh();
            let (mut j, r) = Journal::open(&dir, &mut clay, |c, s| apply(&model, c, s)).unwrap();
            assert_eq!(r, Resumed::default());
            for (k, s) in steps[..55].iter().enumerate() {
                j.record(s).unwrap();
                apply(&model, &mut clay, s).unwrap();
                if k == 49 {
                    j.snapshot(&clay).unwrap();
                }
            }
            j.file.write_all(&encode(56, &steps[55])[..100]).unwrap();
        }
        // The other kind's clay refuses this run's snapshot rather than sculpting on.
        let other = match kind {
            ClayKind::Surface => ClayKind::Volume,
            ClayKind::Volume => ClayKind::Surface,
        };
        let mut wrong = Workpiece::new(other, ClayConfig::default()).unwrap();
        let e = Journal::open(&dir, &mut wrong, |c, s| apply(&model, c, s))
            .err()
            .expect("a snapshot of the other kind is refused");
        assert!(e.to_string().contains("[clay] kind"), "{e}");
        let mut clay = fresh();
        let (j, r) = Journal::open(&dir, &mut clay, |c, s| apply(&model, c, s)).unwrap();
        assert_eq!(
            r,
            Resumed {
                snapshot_step: Some(50),
                replayed: 5,
                torn_tail: true,
                last: Some(steps[54].clone()),
            }
        );
        assert_eq!(j.steps, 55);
        // Killed again at once, before anything was stepped: the last step is still known.
        drop(j);
        let mut again = fresh();
        let (mut j, r) = Journal::open(&dir, &mut again, |c, s| apply(&model, c, s)).unwrap();
        assert_eq!(
            (r.snapshot_step, r.replayed, r.last.as_ref()),
            (Some(55), 0, Some(&steps[54]))
        );
        assert!(again.to_bytes() == clay.to_bytes());
        for s in &steps[55..] {
            j.record(s).unwrap();
            apply(&model, &mut clay, s).unwrap();
            j.applied(&clay).unwrap();
        }
        assert!(
            clay.to_bytes() == whole.to_bytes(),
            "resumed clay differs from the uninterrupted one"
        );
        let _ = std::fs::remove_dir_all(&dir);
    }

    #[test]
    fn a_surface_clay_killed_mid_sculpt_resumes_to_the_uninterrupted_clay() {
        killed_mid_sculpt_resumes_to_the_uninterrupted_clay(ClayKind::Surface);
    }

    #[test]
    fn a_volume_clay_killed_mid_sculpt_resumes_to_the_uninterrupted_clay() {
        killed_mid_sculpt_resumes_to_the_uninterrupted_clay(ClayKind::Volume);
    }
}
