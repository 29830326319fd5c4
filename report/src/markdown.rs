//! `report.md`: every metric's mean and 95 % interval beside the paper's value, the findings
//! against the paper's orderings and claims (by the rule of [`super::summary`]), the paper's
//! Tables I–III per operator, the results per training seed, misses and contact rates, Table IV
//! stated as not simulated, the Steel–Dwass tests pooled and per seed, the sensitivity section and
//! the figures inline.

use std::fmt::Write as _;

use super::figures::DrawnFigure;
use super::sensitivity::{self, SensitivityPoint, by_parameter};
use super::summary::{ALPHA, MetricSummary};
use super::text::{decimals_for, fmt_value, ordering};
use super::{BenchData, Metric, ReportError, ReportJson, interval, paper};
use microassist_envs::Condition;

/// The paper's numbers as printed: three significant figures (71.5, 27.0, 2.28), zero as "0".
fn fmt_paper(v: f64, unit: &str) -> String {
    let digits = decimals_for(v, 3);
    if unit.is_empty() {
        format!("{v:.digits$}")
    } else {
        format!("{v:.digits$} {unit}")
    }
}

fn fmt_p(p: f64) -> String {
    if p < 1e-4 {
        "< 0.0001".into()
    } else {
        format!("{p:.4}")
    }
}

pub(crate) fn render(
    data: &BenchData,
    json: &ReportJson,
    figures: &[DrawnFigure],
) -> Result<String, ReportError> {
    let mut md = String::new();
    // Writing to a String cannot fail; the fmt::Result is discarded through `let _`.
    let p = &data.provenance;
    let _ = writeln!(md, "# Benchmark report: {}\n", p.scenario);
    let _ = writeln!(
        md,
        "Scenario `{}` (SHA-256 `{}`), assistance parameters SHA-256 `{}`, seed {}, microassist \
         {}, oocyte model `{}`. {} episodes in {:.1} s wall time, {:.1} s simulated.\n",
        p.scenario_file,
        p.scenario_sha256,
        p.assistance_sha256,
        p.seed,
        p.version,
        p.oocyte_model.name(),
        data.timing.episodes,
        data.timing.wall_s,
        data.timing.simulated_s
    );
    let _ = writeln!(md, "{}\n", protocol_sentence(&p.protocol));
    if p.models_sha256.is_empty() && p.model_sets.is_empty() {
        let _ = writeln!(md, "Models: none recorded.\n");
    } else if p.model_sets.len() > 1 {
        let _ = writeln!(
            md,
            "| training seed | model file | SHA-256 |\n|---|---|---|"
        );
        for set in &p.model_sets {
            let seed = set
                .training_seed
                .map_or_else(|| "(directory)".to_string(), |s| s.to_string());
            for (file, hash) in &set.models_sha256 {
                let _ = writeln!(md, "| {seed} | `{file}` | `{hash}` |");
            }
        }
        md.push('\n');
    } else {
        let _ = writeln!(md, "| model file | SHA-256 |\n|---|---|");
        for (file, hash) in &p.models_sha256 {
            let _ = writeln!(md, "| `{file}` | `{hash}` |");
        }
        md.push('\n');
    }
    let k = json.training_seeds.len();
    let seeds = if k == 0 {
        "The records name no training seed: every condition counts as one model set.".to_string()
    } else {
        format!(
            "The assisted conditions ran every task against each of {k} model set{} (training \
             seed{} {}); a condition without models ((a)) ran each task once, and its tasks count \
             alike for every seed.",
            if k == 1 { "" } else { "s" },
            if k == 1 { "" } else { "s" },
            json.training_seeds
                .iter()
                .map(u64::to_string)
                .collect::<Vec<_>>()
                .join(", ")
        )
    };
    let _ = writeln!(
        md,
        "Simulated novices stand in for the paper's six participants (A–F). {seeds} Per \
         operator, each value is the mean over that operator's tasks (then over model sets); \
         the average is the mean of the operator means, as in the paper's tables. The paper's own \
         values are printed beside the simulated ones. Every run's row is in `tasks.csv`, the \
         summary in `report.json`.\n"
    );

    render_summary(&mut md, data, json);
    render_findings(&mut md, data, json);
    super::paired::render(&mut md, &json.paired);
    super::paired::render_precision(&mut md, json.precision.as_ref());
    super::variance::render(&mut md, &json.variance);
    super::variance::render_model_sets(&mut md, data, json);
    super::reference::render_controller_alone(&mut md, json.controller_alone.as_ref());

    for metric in Metric::PAPER {
        render_table(&mut md, data, json, metric);
    }
    render_per_seed(&mut md, data, json);
    render_misses(&mut md, data, json);
    super::reference::render_per_start(&mut md, &json.per_start, &data.conditions);

    let _ = writeln!(md, "## Table IV: WWL in NASA-TLX — not simulated\n");
    let _ = writeln!(
        md,
        "The NASA-TLX weighted workload is a questionnaire answered by people; the simulation \
         does not invent one. For reference, the paper's values (average (a) {}, (b) {}, (c) {}; \
         per participant in its Table IV). `tasks.csv` carries envs' `workload_proxy`, which is \
         a property of the simulated motion, not a TLX score.\n",
        paper::TABLE_IV.average[0],
        paper::TABLE_IV.average[1],
        paper::TABLE_IV.average[2]
    );

    render_tests(&mut md, data, json);

    let has = |file: &str| figures.iter().any(|f| f.file == file);
    render_sensitivity(&mut md, &json.sensitivity, has(sensitivity::FIGURE_FILE));

    let _ = writeln!(md, "## Figures\n");
    for f in figures
        .iter()
        .filter(|f| f.file != sensitivity::FIGURE_FILE)
    {
        let _ = writeln!(md, "![{}]({})\n\n{}\n", f.title, f.file, f.caption);
    }
    if !cfg!(feature = "figures") {
        let _ = writeln!(
            md,
            "The figures were not drawn (this build has no `figures` feature).\n"
        );
        return Ok(md);
    }
    for (file, what) in [
        ("fig10_trajectories.svg", "Fig. 10 (trajectories)"),
        ("fig6_gmm.svg", "Fig. 6 (GMM means)"),
        ("fig8_lstm_rollout.svg", "Fig. 8 (LSTM-alone rollout)"),
    ] {
        if !has(file) {
            let _ = writeln!(
                md,
                "{what} is not drawn: the run supplied no data for it.\n"
            );
        }
    }
    Ok(md)
}

fn render_findings(md: &mut String, data: &BenchData, json: &ReportJson) {
    let _ = writeln!(md, "## Findings against the paper\n");
    let paper_conditions: Vec<Condition> = data
        .conditions
        .iter()
        .copied()
        .filter(|c| paper::TABLE_I.average(*c).is_some())
        .collect();
    if paper_conditions.len() < 2 {
        let _ = writeln!(
            md,
            "Fewer than two of the paper's conditions (a), (b), (c) were run: no ordering to \
             compare.\n"
        );
        return;
    }
    for metric in Metric::ALL {
        let Some(table) = metric.paper_table() else {
            continue;
        };
        let sim: Vec<(Condition, f64)> = paper_conditions
            .iter()
            .filter_map(|c| Some((*c, json.conditions.get(c.name())?.metric(metric)?.mean)))
            .collect();
        let ours: Vec<(Condition, f64)> = paper_conditions
            .iter()
            .filter_map(|c| Some((*c, table.average(*c)?)))
            .collect();
        let (s, q) = (ordering(&sim), ordering(&ours));
        let name = metric.name();
        if s == q {
            let _ = writeln!(
                md,
                "- {name}: the simulated ordering of the averages ({s}) matches the paper's ({q})."
            );
        } else {
            let _ = writeln!(
                md,
                "- {name}: **the simulated ordering of the averages ({s}) differs from the \
                 paper's ({q}).**"
            );
        }
    }
    md.push('\n');
    let k = json.training_seeds.len();
    let rule = if k == 0 {
        "With no training seed named, the pooled test alone decides.".to_string()
    } else {
        format!(
            "A claim counts as reproduced only if it holds on the pooled test **and** on a strict \
             majority of the {k} training seeds' tests (more than {}); the pooled test answers \
             the claim with all the data, the majority keeps one unusual model set from carrying \
             it.",
            k / 2
        )
    };
    let _ = writeln!(
        md,
        "The paper's pairwise claims (Sec. V-B), checked with the same test (Steel–Dwass, α = \
         {ALPHA}) on the simulated tasks. The **pooled** line answers each claim: one sample per \
         planned task, its value averaged over the model sets it ran against. A claim of a \
         significant difference holds on a test when p < α and the means are in the paper's \
         direction (\"better\" is lower for time and P_c, higher for P_s); a claim of no \
         significant difference holds when p ≥ α. {rule}\n"
    );
    let _ = writeln!(
        md,
        "| paper's claim | simulated means (pooled) | pooled p | seeds where it holds | \
         reproduced |\n|---|---|---|---|---|"
    );
    for c in &json.claims {
        let m = c.metric;
        let seeds = if c.per_seed.is_empty() {
            "—".to_string()
        } else {
            let list: Vec<String> = c
                .per_seed
                .iter()
                .map(|(s, t)| format!("{s}: {}", if t.holds { "yes" } else { "no" }))
                .collect();
            format!(
                "{}/{} ({})",
                c.seeds_holding,
                c.per_seed.len(),
                list.join(", ")
            )
        };
        let _ = writeln!(
            md,
            "| {} | ({}) {} vs ({}) {} | {}{} | {} | {} |",
            c.claim,
            c.better.name(),
            fmt_value(c.pooled.better_mean * m.scale(), m.unit()),
            c.than.name(),
            fmt_value(c.pooled.than_mean * m.scale(), m.unit()),
            fmt_p(c.pooled.p),
            if c.pooled.holds {
                ""
            } else {
                " (does not hold)"
            },
            seeds,
            if c.reproduced { "yes" } else { "**no**" }
        );
    }
    md.push('\n');
    super::paired::render_claims(md, &json.paired);
}

/// "40.1 s [35.2, 45.0]": a mean with its interval, in the metric's printed unit.
fn fmt_with_interval(s: &MetricSummary, metric: Metric) -> String {
    let (scale, unit) = (metric.scale(), metric.unit());
    format!(
        "{} [{:.1}, {:.1}]",
        fmt_value(s.mean * scale, unit),
        s.ci95.low * scale,
        s.ci95.high * scale
    )
}

fn render_summary(md: &mut String, data: &BenchData, json: &ReportJson) {
    let k = json.training_seeds.len();
    let _ = writeln!(
        md,
        "## Results: means and {:.0} % intervals
",
        100.0 * interval::CONFIDENCE
    );
    let over = if k > 1 {
        format!(
            "over operators and the {k} training seeds: a crossed (pigeonhole) bootstrap that \
             resamples the operators and, independently, the model sets, each with replacement \
             (every operator ran against every model set, so a model set's effect is shared by \
             all operators and is resampled as such)"
        )
    } else {
        "over operators only (one model set: the training seed's variation is not in these \
         intervals): a bootstrap resampling the operators with replacement"
            .to_string()
    };
    let _ = writeln!(
        md,
        "Each cell is the condition's mean and its {:.0} % interval {over}; the interval is the \
         2.5–97.5 % percentiles of {} resamples (ChaCha8 with a fixed seed per condition and \
         metric, so the same data give the same interval). With {} operators a bootstrap \
         interval is somewhat narrower than its nominal level. The paper's printed average is \
         beside each value.\n",
        100.0 * interval::CONFIDENCE,
        interval::RESAMPLES,
        data.operators.len()
    );
    let mut header = String::from("| metric |");
    let mut rule = String::from("|---|");
    for c in &data.conditions {
        let _ = write!(header, " ({c}) sim | ({c}) paper |");
        rule.push_str("---:|---:|");
    }
    let beyond: Vec<&str> = data
        .conditions
        .iter()
        .filter(|c| c.beyond_paper())
        .map(|c| c.name())
        .collect();
    if !beyond.is_empty() {
        let _ = writeln!(
            md,
            "Beyond the paper: {} {} not the paper's system (`c_safe`: condition (c) with P_A(t) \
             routed around the cell wherever the straight way to it would cross the cell outline \
             plus 10 µm; `external`: a caller's policy); the paper has no values for {}.\n",
            beyond.join(", "),
            if beyond.len() == 1 { "is" } else { "are" },
            if beyond.len() == 1 { "it" } else { "them" }
        );
    }
    let _ = writeln!(md, "{header}\n{rule}");
    for metric in Metric::ALL {
        let mut row = format!("| {} |", metric.name());
        for c in &data.conditions {
            let sim = json
                .conditions
                .get(c.name())
                .and_then(|s| s.metric(metric))
                .map_or("—".into(), |s| fmt_with_interval(s, metric));
            let ours = metric
                .paper_table()
                .and_then(|t| t.average(*c))
                .map_or("—".into(), |v| fmt_paper(v, metric.unit()));
            let _ = write!(row, " {sim} | {ours} |");
        }
        let _ = writeln!(md, "{row}");
    }
    md.push('\n');
}

fn render_per_seed(md: &mut String, data: &BenchData, json: &ReportJson) {
    if json.training_seeds.is_empty() {
        return;
    }
    let _ = writeln!(md, "## Results per training seed\n");
    let _ = writeln!(
        md,
        "Each model set on its own: the condition's mean over operators from that set's tasks \
         (a condition without models shows its one set of tasks under every seed).\n"
    );
    let mut header = String::from("| training seed | metric |");
    let mut rule = String::from("|---|---|");
    for c in &data.conditions {
        let _ = write!(header, " ({c}) |");
        rule.push_str("---:|");
    }
    let _ = writeln!(md, "{header}\n{rule}");
    for seed in &json.training_seeds {
        for metric in Metric::PAPER {
            let mut row = format!("| {seed} | {} |", metric.short());
            for c in &data.conditions {
                let v = json
                    .conditions
                    .get(c.name())
                    .and_then(|s| s.metric(metric))
                    .and_then(|s| s.per_seed.get(seed))
                    .map_or("—".into(), |s| {
                        fmt_value(s.mean * metric.scale(), metric.unit())
                    });
                let _ = write!(row, " {v} |");
            }
            let _ = writeln!(md, "{row}");
        }
    }
    md.push('\n');
}

fn render_misses(md: &mut String, data: &BenchData, json: &ReportJson) {
    let _ = writeln!(md, "## Misses and contact rates\n");
    let _ = writeln!(
        md,
        "Eq. 7 divides by every attempt N_t, misses (attempts that touched nothing) included, so \
         a condition that misses more shows a lower P_c and P_s without colliding or rotating \
         any less per contact. Beside P_c and P_s over all attempts: the same over the attempts \
         that touched the cell (contact attempts; per task, 0 without one), and the misses per \
         task, each as mean [{:.0} % interval]. The counts are summed over all runs; \
         `tasks.csv` has them per run.\n",
        100.0 * interval::CONFIDENCE
    );
    let _ = writeln!(
        md,
        "| condition | attempts | contact attempts | misses | misses per task | P_c (all) | \
         P_c (contact) | P_s (all) | P_s (contact) |\n|---|---:|---:|---:|---:|---:|---:|---:|---:|"
    );
    for c in &data.conditions {
        let Some(s) = json.conditions.get(c.name()) else {
            continue;
        };
        let cell = |m: Metric| s.metric(m).map_or("—".into(), |v| fmt_with_interval(v, m));
        let _ = writeln!(
            md,
            "| ({c}) | {} | {} | {} | {} | {} | {} | {} | {} |",
            s.counts.attempts,
            s.counts.contact_attempts,
            s.counts.misses,
            cell(Metric::Misses),
            cell(Metric::CollisionRate),
            cell(Metric::ContactCollisionRate),
            cell(Metric::SuccessRate),
            cell(Metric::ContactSuccessRate)
        );
    }
    md.push('\n');
}

fn render_table(md: &mut String, data: &BenchData, json: &ReportJson, metric: Metric) {
    let Some(table) = metric.paper_table() else {
        return;
    };
    let (scale, unit) = (metric.scale(), metric.unit());
    let _ = writeln!(md, "## {}\n", metric.title());
    let mut header = String::from("| participant |");
    let mut rule = String::from("|---|");
    for c in &data.conditions {
        let _ = write!(header, " ({c}) sim | ({c}) paper |");
        rule.push_str("---:|---:|");
    }
    let _ = writeln!(md, "{header}\n{rule}");
    for o in &data.operators {
        let mut row = format!("| {o} |");
        for c in &data.conditions {
            let sim = json
                .conditions
                .get(c.name())
                .and_then(|s| s.metric(metric))
                .and_then(|m| m.per_operator.get(o))
                .map_or("—".into(), |v| fmt_value(v * scale, unit));
            let ours = table
                .value(o, *c)
                .map_or("—".into(), |v| fmt_paper(v, unit));
            let _ = write!(row, " {sim} | {ours} |");
        }
        let _ = writeln!(md, "{row}");
    }
    let mut row = String::from("| **average** |");
    for c in &data.conditions {
        let sim = json
            .conditions
            .get(c.name())
            .and_then(|s| s.metric(metric))
            .map_or("—".into(), |m| fmt_value(m.mean * scale, unit));
        let ours = table.average(*c).map_or("—".into(), |v| fmt_paper(v, unit));
        let _ = write!(row, " **{sim}** | **{ours}** |");
    }
    let _ = writeln!(md, "{row}\n");
    let mut medians = Vec::new();
    let mut completed = Vec::new();
    for c in &data.conditions {
        if let Some(s) = json.conditions.get(c.name()) {
            if let Some(m) = s.metric(metric) {
                medians.push(format!("({c}) {}", fmt_value(m.median * scale, unit)));
            }
            completed.push(format!("({c}) {}/{}", s.completed, s.runs));
        }
    }
    let _ = writeln!(
        md,
        "Average: mean [{:.0} % interval]. Median over tasks (each averaged over its model sets): \
         {}.\n",
        100.0 * interval::CONFIDENCE,
        medians.join(", ")
    );
    if metric == Metric::CompletionTime {
        let _ = writeln!(
            md,
            "Runs completed within the time limit (a run that is not counts at the limit): {}.\n",
            completed.join(", ")
        );
    }
    let operators_in_paper = data
        .operators
        .iter()
        .filter(|o| paper::PARTICIPANTS.contains(&o.as_str()))
        .count();
    if operators_in_paper < data.operators.len() {
        let _ = writeln!(
            md,
            "Operators other than A–F have no paper value (—); the paper's average is over its \
             six participants.\n"
        );
    }
}

fn render_tests(md: &mut String, data: &BenchData, json: &ReportJson) {
    let _ = writeln!(md, "## Steel–Dwass tests\n");
    let k = data.conditions.len();
    if k < 2 {
        let _ = writeln!(md, "One condition only: no pairwise tests.\n");
        return;
    }
    let _ = writeln!(
        md,
        "All pairs of the {k} conditions, per metric, the tasks as samples; each pair ranked \
         jointly with ties averaged, z = standardised rank sum of the pair's second condition \
         (tie-corrected variance), p = P(Q ≥ √2|z|) for the studentized range Q of {k} means with \
         infinite degrees of freedom (adjusted for the {} comparisons by construction).\n",
        k * (k - 1) / 2
    );
    let _ = writeln!(
        md,
        "### Pooled (answers the paper's claims)\n\nOne sample per planned task: its value \
         averaged over the model sets it ran against (a condition without models: its one run).\n"
    );
    let _ = writeln!(
        md,
        "| metric | pair | z | q | p |\n|---|---|---:|---:|---:|"
    );
    for metric in Metric::PAPER {
        let (Some(ps), Some(stats)) = (
            json.steel_dwass.get(&metric),
            json.steel_dwass_statistics.get(&metric),
        ) else {
            continue;
        };
        for (pair, p) in ps {
            let s = stats.get(pair);
            let _ = writeln!(
                md,
                "| {metric} | {pair} | {} | {} | {} |",
                s.map_or("—".into(), |s| format!("{:.3}", s.z)),
                s.map_or("—".into(), |s| format!("{:.3}", s.q)),
                fmt_p_marked(*p)
            );
        }
    }
    if !json.steel_dwass_per_seed.is_empty() {
        let _ = writeln!(
            md,
            "\n### Per training seed\n\nEach model set's tasks, with the tasks of the conditions \
             without models.\n"
        );
        let _ = writeln!(
            md,
            "| training seed | metric | pair | z | q | p |\n|---|---|---|---:|---:|---:|"
        );
        for (seed, tests) in &json.steel_dwass_per_seed {
            for (metric, pairs) in tests {
                for (pair, t) in pairs {
                    let _ = writeln!(
                        md,
                        "| {seed} | {metric} | {pair} | {:.3} | {:.3} | {} |",
                        t.z,
                        t.q,
                        fmt_p_marked(t.p)
                    );
                }
            }
        }
    }
    let _ = writeln!(md, "\n\\* p < {ALPHA}.\n");
}

fn fmt_p_marked(p: f64) -> String {
    format!("{}{}", fmt_p(p), if p < ALPHA { " *" } else { "" })
}

/// The paper's ordering of (a), (b), (c) for `metric` ("c < a < b"), empty without a table.
fn paper_order_text(metric: Metric) -> String {
    let Some(table) = metric.paper_table() else {
        return String::new();
    };
    let avg: Vec<(Condition, f64)> = [Condition::A, Condition::B, Condition::C]
        .into_iter()
        .filter_map(|c| Some((c, table.average(c)?)))
        .collect();
    ordering(&avg)
}

/// The sensitivity section of `report.md`.
fn render_sensitivity(md: &mut String, points: &[SensitivityPoint], has_figure: bool) {
    let _ = writeln!(
        md,
        "## Sensitivity to the parameters that act only under assistance\n"
    );
    if points.is_empty() {
        let _ = writeln!(
            md,
            "The sensitivity runs were not run for this report: the verdicts above rest on the \
             default value of each parameter that acts only under assistance.\n"
        );
        return;
    }
    let orders: Vec<String> = Metric::PAPER
        .iter()
        .map(|m| format!("{} {}", m.short(), paper_order_text(*m)))
        .collect();
    let _ = writeln!(
        md,
        "One parameter at a time over its literature range, every other at its default, with \
         fixed models. Each value is the condition's mean (over operators, then model sets). ✓ marks \
         a metric whose simulated ordering of (a), (b), (c) is the paper's ({}); ✗ one where it is \
         not — only where the ordering is resolved (every paired difference between the \
         conditions at that value, on the same tasks, has a 95 % interval excluding 0); \
         \"n.r.\": not resolved, no verdict. \"resolved change\": the changes from the centre row \
         (same tasks, paired; 95 % interval excluding 0), or \"none\". **bold**: the centre of \
         the range. For the stylus scale (`env.` keys) that is the \
         scenario's value, the one the tables above ran with; for a trait drawn per operator \
         (`haptic.` keys) every operator is pinned at it, while the tables above ran with each \
         operator's own draw. The centre rows of the drawn traits differ only in which one trait \
         is pinned, so their spread bounds what this section resolves: a difference smaller than \
         it is within the runs' own noise.\n",
        orders.join(", ")
    );
    for (name, list) in by_parameter(points) {
        let first = list[0];
        let unit = if first.unit.is_empty() {
            String::new()
        } else {
            format!(" ({})", first.unit)
        };
        let _ = writeln!(md, "### {name}{unit}\n\nRange from: {}.\n", first.source);
        let conds: Vec<Condition> = Condition::ALL
            .into_iter()
            .filter(|c| list.iter().any(|p| p.conditions.contains_key(c.name())))
            .collect();
        let mut header = String::from("| value |");
        let mut rule = String::from("|---:|");
        for m in Metric::PAPER {
            for c in &conds {
                let _ = write!(header, " {} ({c}) |", m.short());
                rule.push_str("---:|");
            }
            let _ = write!(header, " {} order |", m.short());
            rule.push_str(":---:|");
        }
        header.push_str(" resolved change from the centre |");
        rule.push_str("---|");
        let _ = writeln!(md, "{header}\n{rule}");
        for p in list {
            let value = if p.is_default {
                format!("**{}**", significant(p.value))
            } else {
                significant(p.value)
            };
            let mut row = format!("| {value} |");
            for m in Metric::PAPER {
                for c in &conds {
                    let v = p
                        .conditions
                        .get(c.name())
                        .and_then(|ms| ms.get(&m))
                        .map_or("—".into(), |v| fmt_value(v * m.scale(), m.unit()));
                    let _ = write!(row, " {v} |");
                }
                let resolved = p.ordering_resolved.get(&m).copied().unwrap_or(false);
                let mark = match p.paper_ordering.get(&m) {
                    Some(_) if !resolved => "n.r.",
                    Some(true) => "✓",
                    Some(false) => "✗",
                    None => "—",
                };
                let _ = write!(row, " {mark} |");
            }
            let changes: Vec<String> = p
                .change_from_centre
                .iter()
                .flat_map(|(c, ms)| {
                    ms.iter().filter(|(_, ch)| ch.resolved).map(move |(m, ch)| {
                        let unit = if m.unit() == "%" { "pp" } else { m.unit() };
                        format!("{} ({c}) {:+.1} {unit}", m.short(), ch.mean * m.scale())
                    })
                })
                .collect();
            let changes = if p.is_default {
                "centre".to_string()
            } else if changes.is_empty() {
                "none".to_string()
            } else {
                changes.join(", ")
            };
            let _ = write!(row, " {changes} |");
            let _ = writeln!(md, "{row}");
        }
        md.push('\n');
    }
    if has_figure {
        let _ = writeln!(
            md,
            "![Sensitivity of time, P_c and P_s to each parameter]({})\n\n\
             Sensitivity: per parameter (rows) the mean task completion time, P_c and P_s \
             (columns) of each condition against the parameter's value; grey line: the default; \
             ▲ at the top of a panel: the paper's ordering of (a), (b), (c) holds at that value and is \
             resolved.\n",
            sensitivity::FIGURE_FILE
        );
    }
}

/// `v` with four significant digits and no trailing zeros (273.8612… → 273.9, 0.0550 → 0.055).
fn significant(v: f64) -> String {
    if v == 0.0 || !v.is_finite() {
        return format!("{v}");
    }
    let decimals = decimals_for(v, 4);
    let s = format!("{v:.decimals$}");
    if s.contains('.') {
        s.trim_end_matches('0').trim_end_matches('.').to_string()
    } else {
        s
    }
}

/// The protocol choices of a run in one sentence (report.md's header).
pub(super) fn protocol_sentence(p: &crate::Protocol) -> String {
    let reading = match p.start_reading.as_str() {
        "cell_centre" => "the cell centre",
        _ => "the cell top",
    };
    let mut out = format!(
        "Protocol: start heights read from {reading} (`start_reading = \"{}\"`; x and y at \
         the cell centre)",
        p.start_reading
    );
    match &p.demonstrations {
        Some(d) => {
            let start = match d.start.as_str() {
                "paper_starts" => "from the paper's five starts over the cell centre",
                "mix" => "alternately beside the cell and from the paper's five starts",
                _ => "beside the cell, in the working region",
            };
            let count = d.count.map_or_else(
                || {
                    format!(
                        "recorded until {} samples",
                        d.gmm_samples
                            .max(d.lstm_train_samples + d.lstm_validation_samples)
                    )
                },
                |n| format!("{n} per model set"),
            );
            let _ = write!(
                out,
                "; the expert's demonstrations (`[demos] start = \"{}\"`) started {start}, \
                 {count}; the GMM fitted on at most the first {} samples, the LSTMs on {} \
                 training and {} validation samples (whole demonstrations held out, the split \
                 closest to that share).",
                d.start, d.gmm_samples, d.lstm_train_samples, d.lstm_validation_samples
            );
        }
        None => out.push_str("; the models were not trained in this run."),
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn paper_values_print_as_in_the_paper() {
        assert_eq!(fmt_paper(71.5, "s"), "71.5 s");
        assert_eq!(fmt_paper(27.0, "s"), "27.0 s");
        assert_eq!(fmt_paper(2.28, "%"), "2.28 %");
        assert_eq!(fmt_paper(9.91, "%"), "9.91 %");
        assert_eq!(fmt_paper(0.0, "%"), "0 %");
        assert_eq!(fmt_paper(55.0, ""), "55.0");
    }

    #[test]
    fn orderings_read_ascending_with_ties() {
        use Condition::*;
        assert_eq!(ordering(&[(A, 40.5), (B, 50.0), (C, 29.6)]), "c < a < b");
        assert_eq!(ordering(&[(A, 1.0), (B, 1.0), (C, 0.5)]), "c < a = b");
    }

    #[test]
    fn values_print_with_four_significant_digits() {
        assert_eq!(significant(273.861_278_752_583_1), "273.9");
        assert_eq!(significant(0.055), "0.055");
        assert_eq!(significant(0.175), "0.175");
        assert_eq!(significant(3.5), "3.5");
        assert_eq!(significant(150.0), "150");
        assert_eq!(significant(0.123_456), "0.1235");
        assert_eq!(significant(0.0), "0");
    }
}
