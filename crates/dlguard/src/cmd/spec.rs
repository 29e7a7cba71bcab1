//! `dlguard check --spec ... --fixed ... --mapping ...`: NCubeV-format specifications.
//!
//! Parses the three files, substitutes `fixed`, checks the mapping, and reports the inputs,
//! outputs and constants, the number of comparison atoms and the largest polynomial degree.

use super::{read_file, CmdResult, Failure};
use logic::decimal::exact_text;
use logic::ncubev::{Source, Spec};
use logic::poly::show_term;
use std::fmt::Write as _;
use std::path::{Path, PathBuf};

fn path_arg<'a>(p: &'a Option<PathBuf>, flag: &str) -> Result<&'a Path, Failure> {
    p.as_deref()
        .ok_or_else(|| Failure::input(format!("error: dlguard check --spec needs {flag}")))
}

/// The three files of an NCubeV specification as given on the command line.
pub struct SpecFiles<'a> {
    pub spec: &'a Option<PathBuf>,
    pub fixed: &'a Option<PathBuf>,
    pub mapping: &'a Option<PathBuf>,
}

pub fn check_spec(files: SpecFiles, json: bool) -> CmdResult {
    let formula_path = path_arg(files.spec, "--spec")?;
    let fixed_path = path_arg(files.fixed, "--fixed")?;
    let mapping_path = path_arg(files.mapping, "--mapping")?;
    let (formula_src, fixed_src, mapping_src) = (
        read_file(formula_path)?,
        read_file(fixed_path)?,
        read_file(mapping_path)?,
    );
    let (fname, xname, mname) = (
        formula_path.display().to_string(),
        fixed_path.display().to_string(),
        mapping_path.display().to_string(),
    );
    let spec = Spec::load(
        Source {
            name: &fname,
            text: &formula_src,
        },
        Source {
            name: &xname,
            text: &fixed_src,
        },
        Source {
            name: &mname,
            text: &mapping_src,
        },
    )?;
    let atoms = spec.atom_count();
    // A fractional power such as `^(1/2)` is valid NCubeV syntax but not a polynomial.
    let degree = spec.max_degree();

    let mut out = String::new();
    if json {
        let constants: Vec<_> = spec
            .constants
            .iter()
            .map(|(n, v)| serde_json::json!({ "name": n, "value": exact_text(v) }))
            .collect();
        let definitions: Vec<_> = spec
            .definitions
            .iter()
            .map(|(n, t)| serde_json::json!({ "name": n, "value": show_term(t) }))
            .collect();
        let json = serde_json::json!({
            "formula": fname,
            "inputs": spec.inputs,
            "outputs": spec.outputs,
            "constants": constants,
            "definitions": definitions,
            "atoms": atoms,
            "max_degree": degree.as_ref().ok(),
            "not_polynomial": degree.as_ref().err().map(|e| e.to_string()),
            "warnings": spec.warnings.iter().map(|w| w.to_string()).collect::<Vec<_>>(),
        });
        out = serde_json::to_string_pretty(&json).expect("JSON of plain data");
        out.push('\n');
    } else {
        let _ = writeln!(out, "{fname}: NCubeV specification, parsed and checked");
        let numbered = |names: &[String]| -> String {
            names
                .iter()
                .enumerate()
                .map(|(i, n)| format!("{} {n}", i + 1))
                .collect::<Vec<_>>()
                .join(", ")
        };
        let _ = writeln!(
            out,
            "  inputs ({}):  {}",
            spec.inputs.len(),
            numbered(&spec.inputs)
        );
        let _ = writeln!(
            out,
            "  outputs ({}): {}",
            spec.outputs.len(),
            numbered(&spec.outputs)
        );
        let constants: Vec<String> = spec
            .constants
            .iter()
            .map(|(n, v)| format!("{n} = {}", exact_text(v)))
            .collect();
        let _ = writeln!(out, "  constants:   {}", constants.join(", "));
        if !spec.definitions.is_empty() {
            let _ = writeln!(out, "  definitions:");
            for (n, t) in &spec.definitions {
                let _ = writeln!(out, "    {n} = {}", show_term(t));
            }
        }
        let _ = writeln!(out, "  atoms:       {atoms}");
        match &degree {
            Ok(d) => {
                let _ = writeln!(out, "  max degree:  {d}");
            }
            Err(e) => {
                let _ = writeln!(out, "  max degree:  n/a ({e})");
            }
        }
    }
    print!("{out}");
    for w in &spec.warnings {
        eprintln!("{w}");
    }
    Ok(0)
}
