//! `softsmart study detection|merge`: the Monte-Carlo detection study (softsmart_study), its figures.

use std::path::{Path, PathBuf};

use anyhow::Result;
use clap::Subcommand;
use indicatif::{ProgressBar, ProgressStyle};
use softsmart_study::{Histogram, Roc, Shard, ShardFile, StudyFiles, StudySpec, aggregate, histograms, merge, run};

use super::Staged;

#[derive(Subcommand)]
pub enum StudyCommand {
    /// Runs the detection study (or one shard of it) and writes study.json, trials.json and the figures.
    Detection(DetectionArgs),
    /// Merges shards' folders into the study.json of the unsharded run.
    Merge(MergeArgs),
}

#[derive(clap::Args)]
pub struct DetectionArgs {
    #[arg(long, default_value_t = 1000)]
    trials: u32,
    #[arg(long, default_value_t = 1)]
    seed: u64,
    /// I/N: this shard's trials only (i mod N = I − 1).
    #[arg(long, default_value = "1/1")]
    shard: String,
    #[command(flatten)]
    files: FileArgs,
    #[arg(long)]
    out: PathBuf,
    /// 1: the planar study; 2: the segment's, walls in any direction and circles (softsmart_study::segment).
    #[arg(long, default_value_t = 1, value_parser = clap::value_parser!(u8).range(1..=2))]
    dof: u8,
}

/// The files a study (and `tune`) is made from.
#[derive(clap::Args)]
pub struct FileArgs {
    /// SMART's settings (TOML, over the default: ours with the observer fed the measured pressure, as the scenarios;
    /// `tune` starts from them); the controller's nominal model is the model file's in any case.
    #[arg(long)]
    settings: Option<PathBuf>,
    /// The robot's model file (`identify`'s): the controller's nominal model and the plants' robot, their k, d, α
    /// drawn from it (default: settings/identified-sysid.toml, compiled in).
    #[arg(long)]
    model: Option<PathBuf>,
    /// The lab's plant (`validate-sim --fit-plant`'s file), the regulator drawn about its own (planar study).
    #[arg(long)]
    plant: Option<PathBuf>,
    /// bounds: k, d, α each uniform within the model's nominal ± bound; trials: like the model's trials, with their
    /// per-trial fits' log-normal spread (identified.trial_spread).
    #[arg(long, default_value = "bounds", value_parser = softsmart_study::Plants::parse)]
    plants: softsmart_study::Plants,
}

impl FileArgs {
    fn files(&self) -> StudyFiles<'_> {
        let (settings, model, plant) = (self.settings.as_deref(), self.model.as_deref(), self.plant.as_deref());
        StudyFiles { settings, model, plant, plants: self.plants }
    }
}

#[derive(clap::Args)]
pub struct MergeArgs {
    #[arg(required = true)]
    dirs: Vec<PathBuf>,
    #[arg(long)]
    out: PathBuf,
}

/// Writes `files` (name, text), the ROC plot (`Study::roc`: p90 latency against false detections per hour, log x)
/// and the histograms, all or nothing; prints `summary`.
fn write(out: &Path, files: &[(String, String)], roc: Option<Roc>, hist: &[Histogram], summary: String) -> Result<()> {
    let mut o = Staged::new(out)?;
    files.iter().try_for_each(|(f, text)| std::fs::write(o.path(f), text))?;
    if let Some(roc) = roc {
        let axes = ("false detections per hour (counted, or the free-motion peaks' tail's if none)", "p90 latency (s)");
        let title = "p90 detection latency against false detections";
        crate::plots::xy_log_x(&o.path("roc.png"), title, axes, &roc, true)?;
    }
    hist.iter().try_for_each(|h| crate::plots::histogram(&o.path(h.file), h.title, h.axis, &h.values))?;
    o.commit()?;
    println!("{summary}");
    Ok(())
}

pub fn run_cmd(cmd: StudyCommand) -> Result<()> {
    match cmd {
        StudyCommand::Detection(a) => {
            let shard = Shard::parse(&a.shard)?;
            let bar = ProgressBar::new((0..a.trials).filter(|&i| shard.has(i)).count() as u64);
            bar.set_style(
                ProgressStyle::with_template("{bar:40} {pos}/{len} trials {elapsed}").expect("valid template"),
            );
            if a.dof == 2 {
                let spec = softsmart_study::segment::segment_spec_of(a.trials, a.seed, a.files.files())?;
                let study = softsmart_study::segment::run_segment_study(&spec, shard, &|| bar.inc(1))?;
                bar.finish_and_clear();
                let json = [("study.json".into(), serde_json::to_string_pretty(&study)?)];
                return write(&a.out, &json, None, &study.histograms(), study.summary_line());
            }
            let spec = StudySpec::from_files(a.trials, a.seed, a.files.files())?;
            let records = run(&spec, shard, &|| bar.inc(1))?;
            bar.finish_and_clear();
            let study = aggregate(&spec, &format!("{}/{}", shard.index, shard.count), &records);
            let hist = histograms(&study, &records);
            let mut files = study.files(&spec, &records)?;
            files.push(("trials.json".into(), serde_json::to_string(&ShardFile::new(spec, shard, records))?));
            write(&a.out, &files, Some(study.roc()), &hist, study.report())
        }
        StudyCommand::Merge(a) if softsmart_study::segment::is_segment_study(&a.dirs[0]) => {
            let study = softsmart_study::segment::merge_segment(&a.dirs)?;
            let json = [("study.json".into(), serde_json::to_string_pretty(&study)?)];
            write(&a.out, &json, None, &study.histograms(), study.summary_line())
        }
        StudyCommand::Merge(a) => {
            let shards = a.dirs.iter().map(|d| softsmart_study::read_shard(d)).collect::<Result<Vec<_>, _>>()?;
            let (spec, records) = merge(&shards)?;
            let study = aggregate(&spec, "1/1", &records);
            let files = study.files(&spec, &records)?;
            write(&a.out, &files, Some(study.roc()), &histograms(&study, &records), study.report())
        }
    }
}

#[derive(clap::Args)]
pub struct TuneArgs {
    /// Training trials per evaluation (as many again, from another seed, for the comparison).
    #[arg(long, default_value_t = 100)]
    trials: u32,
    #[arg(long, default_value_t = 1)]
    seed: u64,
    /// Nelder–Mead iterations.
    #[arg(long, default_value_t = 30)]
    iterations: u64,
    #[command(flatten)]
    files: FileArgs,
    /// The tuned settings (TOML).
    #[arg(long)]
    out: PathBuf,
}

/// `softsmart tune`: SMART's gains and threshold tuned on the study's trials (softsmart_study::tune).
pub fn tune(a: TuneArgs) -> Result<()> {
    let files = a.files.files();
    let base = StudySpec::from_files(a.trials, a.seed, files)?;
    let t = softsmart_study::tune::tune(&base, a.trials, a.iterations)?;
    softsmart_data::output::write_atomic(&a.out, &t.settings_file(a.trials, a.seed, a.iterations, &files.options())?)?;
    println!("{}", serde_json::to_string_pretty(&t)?);
    Ok(())
}
