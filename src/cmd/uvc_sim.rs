//! `circum uvc-sim`.

/// Arguments of `circum uvc-sim`.
#[derive(clap::Args)]
pub struct Args {
    /// Remaining arguments (this subcommand is being built).
    #[arg(trailing_var_arg = true, allow_hyphen_values = true)]
    rest: Vec<String>,
}

pub fn run(args: Args) -> anyhow::Result<()> {
    anyhow::bail!(
        "circum uvc-sim is not built yet (arguments: {:?})",
        args.rest
    )
}
