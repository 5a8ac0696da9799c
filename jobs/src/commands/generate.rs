//! `collisiongen generate`: decode one scenario from a prompt, as the pipeline does, and judge it.

use std::path::PathBuf;

use anyhow::{Context, Result, bail};
use clap::Args;
use operators::interpret::by_name;
use operators::prompts::{Prompt, PromptSet, StrikeDirection};
use operators::step1::verdict;
use operators::z::print_lctgen;
use schemas::{CrosswalkRow, DrivableAreaRow, RegionRow};

use crate::generation::{Generated, Retrieval, World};
use crate::summary::TextTable;

/// Decode one collision scenario from a prompt, measure and judge it (step 1).
///
/// Reads the tables of OUT (an ingest output with `regions`, or a `collisiongen run` output).
/// Interprets PROMPT into z and decodes it as the pipeline does: on the regions retrieval
/// ranks for it (those that offer what the striker needs, nearest in map vector first), sample
/// after sample until one realises z (or on --region only), seeded by --seed. Prints z, why
/// each failed sample could not be realised, the per-agent step-1 measures (lane deviation,
/// heading off the nearest and the followed lane, first contact and the sector of the ego it
/// touches, the fields of z the agent disagrees with) and the verdict. With --render, writes
/// the first frame and the impact frame side by side as PATH.png and PATH.svg (ego red,
/// striker orange, the contact point marked).
///
/// Example: collisiongen generate out/demo --prompt "The ego drives straight at 10 m/s towards an intersection. A car coming from the right at 10 m/s strikes the ego's right side after about 3 seconds." --seed 1 --render out/demo/generated
#[derive(Args)]
#[command(verbatim_doc_comment)]
pub struct GenerateArgs {
    pub out: String,
    #[arg(long)]
    pub prompt: String,
    /// Decode on this region only (default: the regions retrieval ranks for the prompt).
    #[arg(long)]
    pub region: Option<String>,
    #[arg(long, default_value_t = 0)]
    pub seed: u64,
    /// Samples to try before giving up.
    #[arg(long, default_value_t = 10)]
    pub tries: usize,
    #[arg(long, default_value = "rules")]
    pub interpreter: String,
    #[command(flatten)]
    pub thresholds: super::pool::ThresholdArgs,
    #[arg(long)]
    pub render: Option<PathBuf>,
}

pub fn run(args: GenerateArgs) -> Result<()> {
    let output = schemas::Output::open_text(&args.out)?;
    let interpretation = by_name(&args.interpreter)?.interpret(&args.prompt)?;
    let explanation = interpretation.explanation.iter().map(|l| format!("- {l}")).collect::<Vec<_>>().join("\n");
    print!("{}", print_lctgen(&interpretation.summary, &explanation, &interpretation.z));
    let world = World::load(&output)?;
    let prompt = Prompt {
        prompt_id: "generate:0000".into(),
        set: PromptSet::Ours,
        text: args.prompt.clone(),
        direction: StrikeDirection::Front,
        intersection: interpretation.z.map.has_intersection(),
    };
    let key = World::prompt_key(args.seed, &prompt);
    let pool: Vec<&RegionRow> = match &args.region {
        Some(id) => {
            vec![world.regions.iter().find(|r| &r.region_id == id).with_context(|| format!("no region `{id}`"))?]
        }
        None => world.retrieve(&prompt, &interpretation, Retrieval::MapVector, 10, key),
    };
    if pool.is_empty() {
        bail!("no region offers what the prompt's striker needs on a road like z's map vector");
    }
    let mut decoded: Option<(&RegionRow, Generated)> = None;
    for j in 0..args.tries {
        let Some(region) = World::pick(&pool, key, j) else { break };
        match world.sample(&prompt, &interpretation, region, key, j) {
            Ok(generated) => {
                decoded = Some((region, generated));
                break;
            }
            Err(why) => println!("sample {j} on region {}: {why}", region.region_id),
        }
    }
    let Some((region, generated)) = decoded else {
        bail!("none of {} samples realises the prompt (reasons above)", args.tries)
    };
    let candidate = &generated.candidate;
    println!(
        "\nscenario {} on region {} of {} ({}), intended impact {}, at {:.1} s",
        candidate.scenario_id,
        region.region_id,
        region.map_id,
        if region.has_intersection { "intersection" } else { "open road" },
        candidate.intended_side.as_deref().unwrap_or("none"),
        candidate.impact_time_s,
    );
    let mut table = TextTable::new(&[
        "agent",
        "role",
        "lane deviation m",
        "heading off nearest °",
        "off followed °",
        "first contact s",
        "sector",
        "disagrees with z",
    ]);
    for m in &generated.measures {
        table.row(vec![
            m.agent.to_string(),
            m.role.name().to_string(),
            format!("{:.2}", m.max_lane_deviation_m),
            format!("{:.1}", m.max_heading_deviation_deg),
            format!("{:.1}", m.max_heading_deviation_followed_deg),
            m.first_collision_step.map_or("–".into(), |k| format!("{:.1}", k as f64 * 0.1)),
            m.impact_side.map_or("–".into(), |s| s.name().to_string()),
            m.z_mismatches.iter().map(|f| f.name()).collect::<Vec<_>>().join(", "),
        ]);
    }
    print!("{}", table.render());
    let judged = verdict(&generated.measures, &args.thresholds.thresholds()?);
    if judged.passed {
        println!("step 1: passed");
    } else {
        println!("step 1: rejected — {}", judged.reasons.join("; "));
    }
    if let Some(path) = args.render {
        let areas: Vec<DrivableAreaRow> =
            output.read_table::<DrivableAreaRow>()?.into_iter().filter(|a| a.map_id == region.map_id).collect();
        let crosswalks: Vec<CrosswalkRow> =
            output.read_table::<CrosswalkRow>()?.into_iter().filter(|c| c.map_id == region.map_id).collect();
        let lanes = world.lanes_by_map.get(&region.map_id).map_or(&[][..], |l| l.as_slice());
        let picture = super::render::collision_picture(
            candidate,
            &generated.measures.iter().map(|m| (m.first_collision_step, m.contact_point)).collect::<Vec<_>>(),
            &operators::render::draw::MapLayers { lanes, drivable_areas: &areas, crosswalks: &crosswalks },
            operators::render::draw::Frame::default(),
            &[],
        );
        super::render::save(&picture, &path)?;
    }
    Ok(())
}
