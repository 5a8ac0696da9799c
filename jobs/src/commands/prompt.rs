//! `collisiongen prompt` and `collisiongen prompts`: interpret a description, list the library.

use anyhow::{Context, Result, bail};
use clap::{Args, ValueEnum};
use operators::interpret::by_name;
use operators::prompts::{PromptSet, library};
use operators::z::print_lctgen;

/// Turn a collision description into the structured representation z.
///
/// Reads PROMPT or --file (English text; with --interpreter structured, z itself in LCTGen's
/// format or as YAML: summary, agents as 8-integer rows with the ego first, map). Prints z in
/// LCTGen's interpreter format (Summary, Explanation, Actor Vector with the ego as V1 and the
/// striker as V2, Map Vector; distances in 5 m bins, speeds in 2.5 m/s bins), then the phrases
/// the interpreter used and those it could not use. Writes nothing.
///
/// Example: collisiongen prompt "The ego drives straight at 10 m/s towards an intersection. A car coming from the right at 36 km/h strikes the ego's right side after about 3 seconds."
#[derive(Args)]
#[command(verbatim_doc_comment)]
pub struct PromptArgs {
    #[arg(required_unless_present = "file")]
    pub prompt: Option<String>,
    /// Read the prompt (or the structured z) from a file.
    #[arg(long, conflicts_with = "prompt")]
    pub file: Option<std::path::PathBuf>,
    /// `rules` (English), `structured` (z as LCTGen text or YAML) or `llm` (an OpenAI-compatible
    /// endpoint: COLLISIONGEN_LLM_BASE_URL, COLLISIONGEN_LLM_MODEL, COLLISIONGEN_LLM_API_KEY,
    /// answers cached in COLLISIONGEN_LLM_CACHE, default out/llm-cache).
    #[arg(long, default_value = "rules")]
    pub interpreter: String,
}

pub fn run(args: PromptArgs) -> Result<()> {
    let prompt = match (&args.prompt, &args.file) {
        (_, Some(path)) => std::fs::read_to_string(path).with_context(|| format!("reading {}", path.display()))?,
        (Some(text), None) => text.clone(),
        (None, None) => bail!("give a PROMPT or --file"),
    };
    let interpreter: Box<dyn operators::interpret::Interpreter> = if args.interpreter == "llm" {
        Box::new(crate::llm::LlmInterpreter::from_env()?)
    } else {
        by_name(&args.interpreter)?
    };
    let interpretation = interpreter.interpret(&prompt)?;
    let explanation = interpretation.explanation.iter().map(|l| format!("- {l}")).collect::<Vec<_>>().join("\n");
    print!("{}", print_lctgen(&interpretation.summary, &explanation, &interpretation.z));
    println!("\nused: {}", interpretation.used.join(" | "));
    if interpretation.unused.is_empty() {
        println!("unused: (none)");
    } else {
        println!("unused: {}", interpretation.unused.join(" | "));
    }
    Ok(())
}

/// List the prompt library: crash reports, concise prompts and ours.
///
/// Generates the prompts of a set from templates and --seed (the same seed always gives the
/// same prompts) and prints one per line: id, strike direction, road context, text. Writes
/// nothing.
///
/// Example: collisiongen prompts --set ours --count 12
#[derive(Args)]
#[command(verbatim_doc_comment)]
pub struct PromptsArgs {
    #[arg(long, value_enum, default_value_t = SetArg::Ours)]
    pub set: SetArg,
    #[arg(long, default_value_t = 240)]
    pub count: usize,
    #[arg(long, default_value_t = 7)]
    pub seed: u64,
}

#[derive(Clone, Copy, ValueEnum)]
pub enum SetArg {
    CrashReport,
    Concise,
    Ours,
}

pub fn list(args: PromptsArgs) -> Result<()> {
    let set = match args.set {
        SetArg::CrashReport => PromptSet::CrashReport,
        SetArg::Concise => PromptSet::Concise,
        SetArg::Ours => PromptSet::Ours,
    };
    let prompts = library(set, args.count, args.seed);
    if prompts.is_empty() {
        bail!("the {} set has no prompts for these settings", set.name());
    }
    for p in &prompts {
        println!(
            "{}\t{}\t{}\t{}",
            p.prompt_id,
            p.direction.name(),
            if p.intersection { "intersection" } else { "open road" },
            p.text
        );
    }
    if prompts.len() < args.count {
        eprintln!("the {} set has only {} distinct prompts", set.name(), prompts.len());
    }
    Ok(())
}
