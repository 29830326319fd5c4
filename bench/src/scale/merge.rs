//! `microassist merge`: a set of shard folders in, the whole run's report out.
//!
//! Before anything is written the parts must be one experiment: the same part format and
//! microassist version as this binary, one build, one scenario document, one list of model sets
//! (training seeds and hashes), one shard count with each shard once, each part holding exactly
//! the tasks its shard plans, and every planned task present exactly once per model set (in the
//! sensitivity runs too). A refusal names the parts and the tasks at fault and writes nothing.
//! Then the records are put back in the whole run's order and the report is written by the same
//! code as `bench`, so `report.json` equals the unsharded run's except `timing`.

use std::collections::{BTreeMap, BTreeSet, HashMap};
use std::path::{Path, PathBuf};

use super::part::{BenchPart, Part, PartBody, PartError, read_part};
use super::{Shard, task_key};
use crate::scenario::{Condition, PlannedTask, Scenario};
use microassist_report::{
    BenchData, Figures, ModelSetProvenance, Provenance, ReportError, SensitivityRun, TaskRecord,
    Timing, WrittenFile, write_report,
};

/// Most problems listed in one refusal (the count of the rest is given).
const MAX_LISTED: usize = 20;

/// Why a merge was refused or failed.
#[derive(Debug, thiserror::Error)]
pub enum MergeError {
    /// The parts do not make one whole run; nothing was written.
    #[error("refusing to merge (nothing written): {0}")]
    Refused(String),
    /// A part could not be read.
    #[error(transparent)]
    Part(#[from] PartError),
    /// The report could not be written.
    #[error("writing the report: {0}")]
    Report(#[from] ReportError),
    /// A file could not be copied.
    #[error("{}: {source}", path.display())]
    Io {
        /// The path.
        path: PathBuf,
        /// The OS error.
        source: std::io::Error,
    },
}

/// A part as read, with its folder.
pub struct LoadedPart {
    /// The folder given.
    pub dir: PathBuf,
    /// Its `part.json`.
    pub part: Part,
}

/// Refuses an output folder that exists and is not empty.
pub fn refuse_existing_output(out: &Path) -> Result<(), MergeError> {
    let occupied = microassist_core::output::is_occupied(out).map_err(|source| MergeError::Io {
        path: out.to_path_buf(),
        source,
    })?;
    if occupied {
        return Err(MergeError::Refused(microassist_core::output::refusal(out)));
    }
    Ok(())
}

/// Reads every part folder (the first unreadable one is the error).
pub fn read_parts(dirs: &[PathBuf]) -> Result<Vec<LoadedPart>, MergeError> {
    if dirs.is_empty() {
        return Err(MergeError::Refused("no parts given".into()));
    }
    dirs.iter()
        .map(|dir| {
            Ok(LoadedPart {
                dir: dir.clone(),
                part: read_part(dir)?,
            })
        })
        .collect()
}

/// A list of problems as one message: the first 20, then how many more.
pub fn listing(what: &str, problems: &[String]) -> String {
    let mut s = format!("{} {what}:", problems.len());
    for p in problems.iter().take(MAX_LISTED) {
        s.push_str("\n  - ");
        s.push_str(p);
    }
    if problems.len() > MAX_LISTED {
        s.push_str(&format!("\n  … and {} more", problems.len() - MAX_LISTED));
    }
    s
}

/// Checks what every part must share: this binary's part format and version, one build, one
/// scenario document, one list of model sets, one shard count with every shard once. Returns
/// the shard count.
pub fn check_common(parts: &[LoadedPart]) -> Result<u32, MergeError> {
    let first = &parts[0];
    let p0 = &first.part.provenance;
    let version = env!("CARGO_PKG_VERSION");
    let mut problems = Vec::new();
    for lp in parts {
        let p = &lp.part.provenance;
        let name = lp.dir.display();
        if p.microassist_version != version {
            problems.push(format!(
                "{name} was made by microassist {}, this is {version}: rerun it with this version",
                p.microassist_version
            ));
        }
        if p.build_sha256 != p0.build_sha256 {
            problems.push(format!(
                "{name} comes from another build (binary sha256 {}) than {} ({})",
                p.build_sha256,
                first.dir.display(),
                p0.build_sha256
            ));
        }
        if p.scenario_sha256 != p0.scenario_sha256 {
            problems.push(format!(
                "{name} is of another scenario ({} `{}`, sha256 {}) than {} ({} `{}`, sha256 {})",
                p.scenario_file,
                p.scenario,
                p.scenario_sha256,
                first.dir.display(),
                p0.scenario_file,
                p0.scenario,
                p0.scenario_sha256
            ));
        }
        if p.models != p0.models {
            problems.push(format!(
                "{name} ran other models than {}: {}",
                first.dir.display(),
                describe_models_difference(&p0.models, &p.models)
            ));
        }
        if p.oocyte_model != p0.oocyte_model {
            problems.push(format!(
                "{name} ran the {} oocyte model, {} the {}",
                p.oocyte_model.name(),
                first.dir.display(),
                p0.oocyte_model.name()
            ));
        }
        if lp.part.shard.count != first.part.shard.count {
            problems.push(format!(
                "{name} is shard {} but {} is shard {}: one run has one shard count",
                lp.part.shard,
                first.dir.display(),
                first.part.shard
            ));
        }
        if std::mem::discriminant(&lp.part.body) != std::mem::discriminant(&first.part.body) {
            problems.push(format!(
                "{name} is another kind of part than {}",
                first.dir.display()
            ));
        }
    }
    if !problems.is_empty() {
        return Err(MergeError::Refused(listing(
            "parts that do not belong to one run",
            &problems,
        )));
    }
    let count = first.part.shard.count;
    let mut seen: BTreeMap<u32, &Path> = BTreeMap::new();
    let mut problems = Vec::new();
    for lp in parts {
        if let Some(other) = seen.insert(lp.part.shard.index, &lp.dir) {
            problems.push(format!(
                "shard {} is given twice: {} and {}",
                lp.part.shard,
                other.display(),
                lp.dir.display()
            ));
        }
    }
    let missing: Vec<String> = (0..count)
        .filter(|i| !seen.contains_key(i))
        .map(|i| Shard { index: i, count }.to_string())
        .collect();
    if !missing.is_empty() {
        problems.push(format!(
            "shard{} {} {} missing",
            if missing.len() > 1 { "s" } else { "" },
            missing
                .iter()
                .take(MAX_LISTED)
                .cloned()
                .collect::<Vec<_>>()
                .join(", "),
            if missing.len() > 1 { "are" } else { "is" }
        ));
    }
    if !problems.is_empty() {
        return Err(MergeError::Refused(problems.join("; ")));
    }
    Ok(count)
}

fn describe_models_difference(a: &[ModelSetProvenance], b: &[ModelSetProvenance]) -> String {
    if a.len() != b.len() {
        return format!("{} model sets against {}", b.len(), a.len());
    }
    for (k, (x, y)) in a.iter().zip(b).enumerate() {
        if x.training_seed != y.training_seed {
            return format!(
                "model set {k} has training seed {:?} against {:?}",
                y.training_seed, x.training_seed
            );
        }
        for (file, hash) in &x.models_sha256 {
            if y.models_sha256.get(file) != Some(hash) {
                return format!(
                    "model set {k} (training seed {:?}): {file} sha256 {} against {hash}",
                    y.training_seed,
                    y.models_sha256.get(file).map_or("absent", String::as_str)
                );
            }
        }
    }
    "the model files differ".into()
}

/// The scenario the parts were run from, re-planned from the document they carry.
pub fn scenario_of(part: &LoadedPart) -> Result<Scenario, MergeError> {
    let p = &part.part.provenance;
    let mut scenario =
        Scenario::from_toml_str(&p.scenario_source, &p.scenario_file).map_err(|e| {
            MergeError::Refused(format!(
                "{}: the scenario it carries does not load with this build: {e}",
                part.dir.display()
            ))
        })?;
    if scenario.sha256() != p.scenario_sha256 {
        return Err(MergeError::Refused(format!(
            "{}: the scenario document does not match its sha256 (the part was edited)",
            part.dir.display()
        )));
    }
    // `bench --model` overrides the file's `cell.model`: the part says what ran.
    scenario.spec.cell.model = p.oocyte_model;
    Ok(scenario)
}

/// The planned tasks and how a record finds its task: (condition, operator, seed) → plan index.
pub struct TaskIndex {
    /// The scenario's tasks.
    pub tasks: Vec<PlannedTask>,
    /// Their keys.
    pub keys: Vec<String>,
    by_identity: HashMap<(Condition, String, u64), usize>,
}

impl TaskIndex {
    /// Indexes the plan of `scenario`.
    pub fn new(scenario: &Scenario) -> Self {
        let tasks = scenario.tasks();
        let keys = tasks
            .iter()
            .map(|t| task_key(scenario.spec.seed, t))
            .collect();
        let by_identity = tasks
            .iter()
            .map(|t| ((t.condition, t.operator.clone(), t.seed), t.index))
            .collect();
        Self {
            tasks,
            keys,
            by_identity,
        }
    }

    /// The plan index of a record's task, if the plan has it.
    pub fn find(&self, r: &TaskRecord) -> Option<usize> {
        self.by_identity
            .get(&(r.condition, r.operator.clone(), r.seed))
            .copied()
    }

    /// A task in words for a refusal: `task 7 (20240611/C/b/2)`.
    pub fn name(&self, i: usize) -> String {
        format!("task {i} ({})", self.keys[i])
    }
}

/// Places records into their plan slots: `expected(i)` lists the model-set training seeds task
/// `i` must have run against. Returns, per task, the records in model-set order, or the list of
/// missing, duplicated and unknown runs. `context` names the record set (`""` or a sensitivity
/// point).
fn place_records<'a>(
    index: &TaskIndex,
    parts: impl Iterator<Item = (&'a Path, &'a [TaskRecord])>,
    expected: &dyn Fn(usize) -> Vec<Option<u64>>,
    wanted: &dyn Fn(usize) -> bool,
    context: &str,
    problems: &mut Vec<String>,
) -> BTreeMap<usize, Vec<TaskRecord>> {
    let mut found: BTreeMap<(usize, Option<u64>), (&Path, TaskRecord)> = BTreeMap::new();
    for (dir, records) in parts {
        for r in records {
            let Some(i) = index.find(r).filter(|&i| wanted(i)) else {
                problems.push(format!(
                    "{}{context}: a record of operator {} condition {} seed {} that is not a \
                     planned task",
                    dir.display(),
                    r.operator,
                    r.condition,
                    r.seed
                ));
                continue;
            };
            if let Some((other, _)) = found.get(&(i, r.training_seed)) {
                problems.push(format!(
                    "{}{context} twice{}: in {} and {}",
                    index.name(i),
                    seed_words(r.training_seed),
                    other.display(),
                    dir.display()
                ));
                continue;
            }
            found.insert((i, r.training_seed), (dir, r.clone()));
        }
    }
    let mut out = BTreeMap::new();
    for i in (0..index.tasks.len()).filter(|&i| wanted(i)) {
        let mut runs = Vec::new();
        for seed in expected(i) {
            match found.remove(&(i, seed)) {
                Some((_, r)) => runs.push(r),
                None => problems.push(format!(
                    "{}{context} missing{}",
                    index.name(i),
                    seed_words(seed)
                )),
            }
        }
        out.insert(i, runs);
    }
    for ((i, seed), (dir, _)) in found {
        problems.push(format!(
            "{}{context}: a run{} in {} that the models do not have",
            index.name(i),
            seed_words(seed),
            dir.display()
        ));
    }
    out
}

fn seed_words(seed: Option<u64>) -> String {
    seed.map_or_else(String::new, |s| format!(" (training seed {s})"))
}

/// Checks that each part planned exactly its shard's tasks.
pub fn check_planned(
    parts: &[LoadedPart],
    index: &TaskIndex,
    planned: impl Fn(&Part) -> &[String],
    problems: &mut Vec<String>,
) {
    for lp in parts {
        let shard = lp.part.shard;
        let want: Vec<&String> = index.keys.iter().filter(|k| shard.owns(k)).collect();
        let have: Vec<&String> = planned(&lp.part).iter().collect();
        if want != have {
            let w: BTreeSet<&String> = want.iter().copied().collect();
            let h: BTreeSet<&String> = have.iter().copied().collect();
            let extra: Vec<&&String> = h.difference(&w).take(3).collect();
            let absent: Vec<&&String> = w.difference(&h).take(3).collect();
            problems.push(format!(
                "{} (shard {shard}) planned other tasks than shard {shard} of this scenario \
                 has: {} planned against {}; not in the shard: {extra:?}; left out: {absent:?}",
                lp.dir.display(),
                have.len(),
                want.len()
            ));
        }
    }
}

/// The training seeds of a part's model sets, in run order.
fn model_seeds(part: &LoadedPart) -> Vec<Option<u64>> {
    part.part
        .provenance
        .models
        .iter()
        .map(|m| m.training_seed)
        .collect()
}

/// Merges bench parts (their common checks passed, `scenario` theirs, `index` its tasks) into
/// the whole run's report in `out`.
fn merge_bench(
    parts: &[LoadedPart],
    scenario: &Scenario,
    index: &TaskIndex,
    out: &Path,
) -> Result<Vec<WrittenFile>, MergeError> {
    let bench: Vec<(&Path, &BenchPart)> = parts
        .iter()
        .filter_map(|lp| match &lp.part.body {
            PartBody::Bench(b) => Some((lp.dir.as_path(), b)),
            PartBody::Sweep(_) => None,
        })
        .collect();
    let model_seeds = model_seeds(&parts[0]);
    let mut problems = Vec::new();
    check_planned(
        parts,
        index,
        |p| match &p.body {
            PartBody::Bench(b) => &b.planned,
            PartBody::Sweep(_) => &[],
        },
        &mut problems,
    );
    let expected = |i: usize| {
        if index.tasks[i].condition.needs_models() {
            model_seeds.clone()
        } else {
            vec![None]
        }
    };
    let placed = place_records(
        index,
        bench.iter().map(|(d, b)| (*d, b.tasks.as_slice())),
        &expected,
        &|_| true,
        "",
        &mut problems,
    );
    let owners: Vec<&Path> = bench
        .iter()
        .filter(|(_, b)| b.owns_figures)
        .map(|(d, _)| *d)
        .collect();
    if owners.len() > 1 {
        problems.push(format!(
            "more than one part ran the figures' episodes: {}",
            owners
                .iter()
                .map(|d| d.display().to_string())
                .collect::<Vec<_>>()
                .join(", ")
        ));
    }
    let first_seed = model_seeds.first().copied().flatten();
    let sensitivity = merge_sensitivity(index, &bench, &placed, first_seed, &mut problems);
    if !problems.is_empty() {
        return Err(MergeError::Refused(listing(
            "problems in the parts",
            &problems,
        )));
    }
    let tasks: Vec<TaskRecord> = placed.into_values().flatten().collect();
    let mut trajectories: Vec<_> = bench
        .iter()
        .flat_map(|(_, b)| b.trajectories.iter().cloned())
        .collect();
    // The expert's first, then the traced tasks in plan order (as the whole run draws them).
    trajectories.sort_by_key(|t| t.task.map_or(0, |i| i + 1));
    let owner = bench.iter().find(|(_, b)| b.owns_figures).map(|(_, b)| *b);
    let p0 = &parts[0].part.provenance;
    let data = BenchData {
        conditions: scenario.spec.conditions.clone(),
        operators: scenario.spec.operators.clone(),
        tasks,
        sensitivity,
        timing: Timing {
            episodes: parts.iter().map(|p| p.part.timing.episodes).sum(),
            // The shards' wall times added up: the machine time the run took, whatever ran in
            // parallel.
            wall_s: parts.iter().map(|p| p.part.timing.wall_s).sum(),
            simulated_s: parts.iter().map(|p| p.part.timing.simulated_s).sum(),
        },
        provenance: Provenance {
            seed: scenario.spec.seed,
            scenario: scenario.spec.name.clone(),
            scenario_file: p0.scenario_file.clone(),
            scenario_sha256: p0.scenario_sha256.clone(),
            assistance_sha256: scenario.spec.assistance.sha256(),
            oocyte_model: scenario.spec.cell.model,
            version: p0.microassist_version.clone(),
            models_sha256: Provenance::first_set_hashes(&p0.models),
            model_sets: p0.models.clone(),
            protocol: scenario.protocol(),
        },
        figures: Figures {
            trajectories: trajectories.into_iter().map(|t| t.trajectory).collect(),
            gmm: owner.and_then(|b| b.gmm.clone()),
            lstm_rollout: owner.and_then(|b| b.lstm_rollout.clone()),
        },
        // Reference runs are made by whole runs only; the merged report says so.
        controller_alone: None,
        precision: None,
    };
    let mut written = write_report(out, &data)?;
    if let Some(dir) = parts
        .iter()
        .find(|lp| matches!(&lp.part.body, PartBody::Bench(b) if b.owns_figures))
        .map(|lp| &lp.dir)
    {
        written.extend(copy_trained(dir, out)?);
    }
    Ok(written)
}

/// The sensitivity runs: every part must have the same points; each point's assisted records are
/// placed like the main run's (first model set only), and (a)'s main records stand beside them.
fn merge_sensitivity(
    index: &TaskIndex,
    bench: &[(&Path, &BenchPart)],
    placed: &BTreeMap<usize, Vec<TaskRecord>>,
    first_seed: Option<u64>,
    problems: &mut Vec<String>,
) -> Vec<SensitivityRun> {
    let (dir0, b0) = bench[0];
    let points: Vec<(String, f64)> = b0
        .sensitivity
        .iter()
        .map(|p| (p.parameter.clone(), p.value))
        .collect();
    for (dir, b) in bench {
        let theirs: Vec<(String, f64)> = b
            .sensitivity
            .iter()
            .map(|p| (p.parameter.clone(), p.value))
            .collect();
        if theirs != points {
            problems.push(format!(
                "{} has other sensitivity points ({}) than {} ({})",
                dir.display(),
                theirs.len(),
                dir0.display(),
                points.len()
            ));
            return Vec::new();
        }
    }
    let unassisted: Vec<TaskRecord> = placed
        .iter()
        .filter(|(i, _)| !index.tasks[**i].condition.needs_models())
        .flat_map(|(_, r)| r.iter().cloned())
        .collect();
    let assisted = |i: usize| index.tasks[i].condition.needs_models();
    b0.sensitivity
        .iter()
        .enumerate()
        .map(|(k, p)| {
            let context = format!(" at {} = {}", p.parameter, p.value);
            let runs = place_records(
                index,
                bench
                    .iter()
                    .map(|(d, b)| (*d, b.sensitivity[k].tasks.as_slice())),
                &|_| vec![first_seed],
                &assisted,
                &context,
                problems,
            );
            let mut tasks = unassisted.clone();
            tasks.extend(runs.into_values().flatten());
            SensitivityRun {
                parameter: p.parameter.clone(),
                unit: p.unit.clone(),
                source: p.source.clone(),
                value: p.value,
                is_default: p.is_default,
                tasks,
            }
        })
        .collect()
}

/// Copies the trained models and demonstrations (`models*/`, `demos*/`) of the figures' part.
fn copy_trained(part: &Path, out: &Path) -> Result<Vec<WrittenFile>, MergeError> {
    let io = |path: &Path| {
        let path = path.to_path_buf();
        move |source| MergeError::Io { path, source }
    };
    let mut written = Vec::new();
    let mut entries: Vec<PathBuf> = std::fs::read_dir(part)
        .map_err(io(part))?
        .filter_map(|e| e.ok().map(|e| e.path()))
        .filter(|p| {
            p.is_dir()
                && p.file_name()
                    .and_then(|n| n.to_str())
                    .is_some_and(|n| n.starts_with("models") || n.starts_with("demos"))
        })
        .collect();
    entries.sort();
    for src in entries {
        let Some(name) = src.file_name() else {
            continue;
        };
        let dst = out.join(name);
        copy_dir(&src, &dst).map_err(io(&dst))?;
        written.push(WrittenFile {
            path: dst,
            what: format!("copied from {}", src.display()),
        });
    }
    Ok(written)
}

fn copy_dir(src: &Path, dst: &Path) -> std::io::Result<()> {
    std::fs::create_dir(dst)?;
    for entry in std::fs::read_dir(src)? {
        let entry = entry?;
        let to = dst.join(entry.file_name());
        if entry.file_type()?.is_dir() {
            copy_dir(&entry.path(), &to)?;
        } else {
            std::fs::copy(entry.path(), &to)?;
        }
    }
    Ok(())
}

/// Reads the parts in `dirs` and merges them into `out`, whatever kind of part they are.
pub fn merge(dirs: &[PathBuf], out: &Path) -> Result<Vec<WrittenFile>, MergeError> {
    refuse_existing_output(out)?;
    let parts = read_parts(dirs)?;
    check_common(&parts)?;
    let scenario = scenario_of(&parts[0])?;
    let index = TaskIndex::new(&scenario);
    match &parts[0].part.body {
        PartBody::Bench(_) => merge_bench(&parts, &scenario, &index, out),
        PartBody::Sweep(_) => merge_sweep(&parts, &scenario, &index, out),
    }
}

/// Merges the parts of one sweep round: the same sweep file, round, history and points in every
/// part, every point's runs present exactly once; then the round's points are evaluated and the
/// sweep's folder is written with the history before them.
fn merge_sweep(
    parts: &[LoadedPart],
    scenario: &Scenario,
    index: &TaskIndex,
    out: &Path,
) -> Result<Vec<WrittenFile>, MergeError> {
    use crate::scale::sweep::{Sweep, evaluate, unit_key};
    let sweeps: Vec<(&Path, &crate::scale::part::SweepPart)> = parts
        .iter()
        .filter_map(|lp| match &lp.part.body {
            PartBody::Sweep(s) => Some((lp.dir.as_path(), s)),
            PartBody::Bench(_) => None,
        })
        .collect();
    let (dir0, s0) = sweeps[0];
    let mut problems = Vec::new();
    for (dir, s) in &sweeps {
        let what = if s.sweep_source != s0.sweep_source {
            Some("another sweep file")
        } else if s.round != s0.round {
            Some("another round")
        } else if s.history != s0.history {
            Some("another history")
        } else if s.points != s0.points {
            Some("other points")
        } else if s.records.len() != s.points.len() {
            Some("records not aligned with its points")
        } else {
            None
        };
        if let Some(w) = what {
            problems.push(format!("{} has {w} than {}", dir.display(), dir0.display()));
        }
    }
    if !problems.is_empty() {
        return Err(MergeError::Refused(listing(
            "parts that are not one sweep round",
            &problems,
        )));
    }
    let sweep = Sweep::from_str(
        &s0.sweep_source,
        &s0.sweep_origin,
        Path::new("."),
        Some(scenario.clone()),
    )
    .map_err(|e| MergeError::Refused(format!("{}: {e}", dir0.display())))?;
    let model_seeds = model_seeds(&parts[0]);
    let in_sweep = |i: usize| sweep.conditions.contains(&index.tasks[i].condition);
    let expected = |i: usize| {
        if index.tasks[i].condition.needs_models() {
            model_seeds.clone()
        } else {
            vec![None]
        }
    };
    // Each part must hold exactly its shard's runs.
    for (dir, s) in &sweeps {
        let shard = parts
            .iter()
            .find(|lp| lp.dir.as_path() == *dir)
            .map(|lp| lp.part.shard);
        for (p, recs) in s.points.iter().zip(&s.records) {
            for r in recs {
                if let (Some(i), Some(shard)) = (index.find(r), shard)
                    && !shard.owns(&unit_key(p.index, &index.keys[i]))
                {
                    problems.push(format!(
                        "{}: point {} {} is not in shard {shard}",
                        dir.display(),
                        p.index,
                        index.name(i)
                    ));
                }
            }
        }
    }
    let mut evaluated = s0.history.clone();
    for (k, point) in s0.points.iter().enumerate() {
        let context = format!(" at point {}", point.index);
        let placed = place_records(
            index,
            sweeps.iter().map(|(d, s)| (*d, s.records[k].as_slice())),
            &expected,
            &in_sweep,
            &context,
            &mut problems,
        );
        if problems.is_empty() {
            let records: Vec<TaskRecord> = placed.into_values().flatten().collect();
            evaluated.push(
                evaluate(&sweep, point, records)
                    .map_err(|e| MergeError::Refused(format!("point {}: {e}", point.index)))?,
            );
        }
    }
    if !problems.is_empty() {
        return Err(MergeError::Refused(listing(
            "problems in the parts",
            &problems,
        )));
    }
    crate::scale::sweep::output::write_sweep(out, &sweep, &evaluated, s0.round + 1).map_err(
        |source| MergeError::Io {
            path: out.to_path_buf(),
            source,
        },
    )
}
