//! `myostim limits show`.

use anyhow::Result;

use crate::cli::LimitsCommand;

pub fn run(cmd: &LimitsCommand) -> Result<()> {
    match cmd {
        LimitsCommand::Show { limits, out } => {
            crate::cmd::check_paths(
                &[("--limits", limits.as_deref())],
                &[("--out", out.as_deref())],
                false,
            )?;
            let l = myostim_host::limits::load(limits.as_deref())?;
            let text = myostim_host::limits::to_toml(&l);
            match out {
                Some(path) => {
                    myostim_host::io::write_atomic(path, |w| w.write_all(text.as_bytes()))?
                }
                None => print!("{text}"),
            }
            Ok(())
        }
    }
}
