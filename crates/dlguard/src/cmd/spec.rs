//! `dlguard check --spec ... --fixed ... --mapping ...`: NCubeV-format specifications.

use super::CmdResult;

pub fn check_spec(_args: &super::check::Args) -> CmdResult {
    Err(super::Failure::input("dlguard check --spec: not implemented yet"))
}
