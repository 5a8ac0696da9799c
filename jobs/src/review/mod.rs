//! `collisiongen review`: the kept scenarios in a browser, reviewed by hand before they become
//! a dataset (the paper reviews its whole collision set before it is Collision2k).
//!
//! * [`catalog`]: the run's scenarios with what a reviewer filters on, and their animations.
//! * [`decisions`]: the append-only `reviews` table and the rejections `rescore` honours.
//! * [`pages`]: the gallery and scenario pages, shared by the server and the static export.
//! * [`server`]: the local web app.

pub mod catalog;
pub mod decisions;
pub mod pages;
pub mod server;

use std::path::{Path, PathBuf};

use anyhow::{Context, Result};
use clap::Args;

use catalog::Catalog;
use decisions::Decisions;
use pages::Session;

/// Review a run's scenarios in a browser: gallery, playback, accept / reject.
///
/// Serves a local web app over the tables of OUT (a `collisiongen run` output): a gallery of
/// D_C (and of any step-1 / step-2 outcome) filtered by prompt set, intended and measured impact
/// side, intersection or open road, feasible-trajectory count and review state; and a page per
/// scenario that plays its 5 s (the frames `render` draws), with the prompt, z, the step-1
/// measures and the best and worst vocabulary trajectories with their PDM scores.
///
/// Keys on a scenario page: a accept, r reject (type a reason, Enter), n next, p previous,
/// space play / pause, ← → step, i jump to the first contact, g back to the gallery.
///
/// Decisions are appended to OUT's `reviews` table, one part each, so they survive restarts and
/// several reviewers (the latest decision on a scenario counts). `collisiongen rescore OUT`
/// then drops rejected members from `datasets`; every other member keeps its split.
///
/// With --export DIR it writes the gallery and the scenario pages as static HTML instead
/// (read-only: decisions are shown, not taken), to open from disk or publish.
///
/// Examples:
///   collisiongen review out/demo-run                        then open http://127.0.0.1:8471/
///   collisiongen review out/demo-run --port 0 --reviewer ana
///   collisiongen review out/demo-run --export out/gallery --limit 200
#[derive(Args)]
#[command(verbatim_doc_comment)]
pub struct ReviewArgs {
    /// A `collisiongen run` output (folder, file:// or s3://).
    pub out: String,
    /// Port to listen on (0: any free port; the address is printed).
    #[arg(long, default_value_t = 8471)]
    pub port: u16,
    /// Address to listen on. The default serves this machine only; 0.0.0.0 exposes the app
    /// (and its accept / reject) to the network.
    #[arg(long, default_value = "127.0.0.1")]
    pub host: std::net::IpAddr,
    /// The reviewer's name the pages start with (each browser remembers the last one typed).
    #[arg(long)]
    pub reviewer: Option<String>,
    /// Write the gallery and scenario pages as static HTML into DIR instead of serving them.
    #[arg(long, value_name = "DIR")]
    pub export: Option<PathBuf>,
    /// With --export: at most this many scenario pages (the gallery's first, D_C then D_R).
    #[arg(long, requires = "export")]
    pub limit: Option<usize>,
}

pub fn run(args: ReviewArgs) -> Result<()> {
    let output = schemas::Output::open_text(&args.out)?;
    let catalog = Catalog::load(&output)?;
    match &args.export {
        Some(dir) => export(&catalog, &Decisions::load(&output)?, dir, args.limit),
        None => server::serve(catalog, output, args.host, args.port, args.reviewer),
    }
}

fn write(path: &Path, bytes: impl AsRef<[u8]>) -> Result<()> {
    if let Some(parent) = path.parent() {
        std::fs::create_dir_all(parent).with_context(|| format!("creating {}", parent.display()))?;
    }
    std::fs::write(path, bytes).with_context(|| format!("writing {}", path.display()))
}

/// The static gallery: DIR/index.html and DIR/s/<scenario>/{index.html, thumb.png}, the same
/// pages the server sends without its token.
fn export(catalog: &Catalog, decisions: &Decisions, dir: &Path, limit: Option<usize>) -> Result<()> {
    let session = Session { token: None, reviewer: None };
    let mut members: Vec<_> = catalog.entries.iter().filter(|e| e.outcome == catalog::Outcome::InDataset).collect();
    // D_C first: it is what the review is for.
    members.sort_by_key(|e| (e.dataset != "collision", e.scenario_id.clone()));
    let chosen: Vec<_> = members.into_iter().take(limit.unwrap_or(usize::MAX)).collect();
    let progress = progress::Progress::started("collisiongen review", true, "export", chosen.len() as u64, "scenarios");
    let mut written = 0;
    for entry in &chosen {
        let folder = dir.join(&entry.path);
        let Some(page) = pages::scenario(catalog, entry, decisions, &session) else { continue };
        write(&folder.join("index.html"), page)?;
        if let Some(png) = pages::thumbnail(catalog, entry) {
            write(&folder.join("thumb.png"), png)?;
        }
        written += 1;
        progress.inc(1);
    }
    progress.finish();
    // The gallery lists what was exported, so that no card leads nowhere.
    let location = format!("{} (exported)", catalog.location);
    write(&dir.join("index.html"), pages::gallery(&location, &chosen, decisions, &session))?;
    println!(
        "wrote {} (gallery of {written} scenarios) and {written} scenario pages",
        dir.join("index.html").display()
    );
    Ok(())
}
