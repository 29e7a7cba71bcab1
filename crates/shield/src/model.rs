//! The bundled dL model (`models/highway/abz25.kyx`) and its NN controller entry, the source of
//! every monitor: one definition for the command line and the Python package, so that both
//! synthesise the same monitor from the same text. Not the monitor itself (`monitor`).

/// The bundled highway model, so that a monitor has a default model on a fresh clone, from any
/// working directory, and in an installed Python package.
pub const BUNDLED_MODEL: &str = include_str!("../../../models/highway/abz25.kyx");

/// The name under which the bundled model is reported (its path in the repository).
pub const BUNDLED_MODEL_NAME: &str = "models/highway/abz25.kyx";

/// The entry that defines the NN controller (`NNctrl`).
pub const NN_CONTROLLER_ENTRY: &str = "ABZ/NN controller step";

/// The bundled model, parsed.
pub fn bundled() -> Result<logic::Archive, Box<logic::Diagnostic>> {
    logic::parse_archive(BUNDLED_MODEL_NAME, BUNDLED_MODEL).map_err(Box::new)
}

/// The model's NN controller entry, or the message naming the missing entry.
pub fn nn_controller_entry(archive: &logic::Archive) -> Result<&logic::Entry, String> {
    archive
        .entries
        .iter()
        .find(|e| e.name == NN_CONTROLLER_ENTRY)
        .ok_or_else(|| format!("the model has no entry \"{NN_CONTROLLER_ENTRY}\""))
}

#[cfg(test)]
mod tests {
    #[test]
    fn the_bundled_model_has_the_controller_entry() {
        let a = super::bundled().unwrap();
        assert!(super::nn_controller_entry(&a).is_ok());
    }
}
