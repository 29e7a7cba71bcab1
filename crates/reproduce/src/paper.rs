//! The paper's numbers (ABZ 2025, "Verification of Autonomous Neural Car Control with KeYmaera
//! X"), to print beside ours. Sources: its Table "Verification using KeYmaera X", the
//! verification table, Table 1, and the text of its results section.

/// KeYmaera X proof durations (ms, QE included) by this project's entry name.
pub const KEYMAERA_X_MS: [(&str, u64); 8] = [
    ("ABZ/safeBackT invariant", 21_362),
    ("ABZ/safeFrontT invariant", 14_471),
    ("ABZ/Safety - Back", 14_701),
    ("ABZ/Safety - Front", 16_407),
    ("ABZ/Refinement Controller", 4_093),
    ("ABZ/Refinement modelNN", 2_878),
    ("ABZ/Safety Back - NN", 1_249),
    // The ModelPlex simplification lemma ("ModelPlex simp").
    ("lemma", 104_634),
];

/// NN verification: hours, counterexample regions.
pub const VERIFICATION: [(&str, f64, u64); 2] = [("first", 3.6, 14_917), ("improved", 1.9, 11_059)];

/// Replay crash counts per network: (env, NN crashes, always-brake crashes); regions as above
/// (the improved network's 11,059 less 122 invalidated by Float32 rounding: 10,937).
pub const REPLAY: [(&str, &str, u64, u64, u64); 5] = [
    ("first", "default", 538, 0, 14_917),
    ("first", "weak-brake", 617, 0, 14_917),
    ("first", "braking", 3_593, 0, 14_917),
    ("improved", "default", 4_852, 181, 10_937),
    ("improved", "braking", 8_713, 40, 10_937),
];

/// Table 1 (the first network): (env, controller, reward mean, reward std, crash %).
pub const TABLE1: [(&str, &str, f64, f64, f64); 6] = [
    ("Idm", "Nn", 17.63, 0.21, 0.0),
    ("Idm", "Monitor", 16.72, 0.32, 0.0),
    ("Idm", "Shield", 17.63, 0.21, 0.0),
    ("Braking", "Nn", 5.44, 1.27, 99.6),
    ("Braking", "Monitor", 16.47, 0.05, 0.0),
    ("Braking", "Shield", 16.47, 0.05, 0.0),
];

/// The improved network in braking traffic (the text of the results section).
pub const IMPROVED_BRAKING: (f64, f64, f64) = (16.08, 0.07, 0.0);
