//! `circum replay`.

/// Arguments of `circum replay`.
#[derive(clap::Args)]
pub struct Args {
    /// Remaining arguments (this subcommand is being built).
    #[arg(trailing_var_arg = true, allow_hyphen_values = true)]
    rest: Vec<String>,
}

pub fn run(args: Args) -> anyhow::Result<()> {
    anyhow::bail!(
        "circum replay is not built yet (arguments: {:?})",
        args.rest
    )
}
