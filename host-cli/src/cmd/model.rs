//! `myostim model show`.

use anyhow::Result;
use myostim_core::knee::KneeParams;

use crate::cli::{ModelCommand, ModelKind};

pub fn run(cmd: &ModelCommand) -> Result<()> {
    match cmd {
        ModelCommand::Show { which, out } => {
            crate::cmd::check_paths(&[], &[("--out", out.as_deref())], false)?;
            let text = match which {
                ModelKind::Knee => myostim_host::model::to_toml(&KneeParams::default()),
            };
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
