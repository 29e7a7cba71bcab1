//! Search settings. Each optimisation is one named switch (as nnenum's `Settings`), so an
//! ablation is one flag; none of them affects soundness, only speed.

/// Optimisation switches and numeric tolerances of the star-set search.
#[derive(Clone, Debug, PartialEq)]
pub struct Settings {
    /// Decide a neuron's phase from the exact range of its pre-activation over the star's
    /// input box before resorting to LPs.
    pub interval_fix: bool,
    /// Keep one concrete point (witness) per star: a neuron whose witness value is positive only
    /// needs the LP for its lower bound, and vice versa (halves the LPs).
    pub witness_one_sided: bool,
    /// How many points (LP solutions) a star keeps as sign evidence for the one-sided test.
    pub point_pool: usize,
    /// How many multiplier vectors of earlier neuron LPs a star keeps to decide later neurons
    /// without an LP (a certified dual bound; 0 disables it).
    pub dual_pool: usize,
    /// Before and during the splitting of a layer, bound the remaining layers with symbolic
    /// intervals (linear lower/upper functions of the input) and prune the subtree when no
    /// unsafe disjunct is reachable.
    pub overapprox: bool,
    /// Bound the hidden neurons in the over-approximation by back-substitution (tighter,
    /// quadratic in depth) instead of forward symbolic intervals.
    pub backsub_bounds: bool,
    /// Run the over-approximation after every split, not only at layer starts.
    pub overapprox_every_split: bool,
    /// When the box test on the over-approximation is inconclusive, solve one LP over the star
    /// with the relaxed output constraints.
    pub overapprox_lp: bool,
    /// Skip that LP when one of the star's known points (its pool of LP solutions and
    /// witnesses, and its box-contraction points) satisfies every relaxed output row: the LP is
    /// feasible then and could not exclude the disjunct. Only ever skips an exclusion attempt,
    /// so it cannot make a verdict less conservative.
    pub overapprox_point_skip: bool,
    /// Project the inputs whose (relaxed) box is a point out of the search's LPs before solving
    /// them (`crate::lp_project`): a smaller LP that is a relaxation of the original, so its
    /// infeasibility, its lower bounds and its multipliers are valid for the original.
    pub lp_project_narrow: bool,
    /// Take the neurons of a layer in the order of a split score from the over-approximation
    /// (sensitivity of the closest output bound times the relaxation gap) instead of by index.
    pub split_by_score: bool,
    /// Shrink the star's input box by LPs after a split (tighter interval and relaxation
    /// bounds, fewer branches; `2n` LPs per child, skipped where a bound's attaining point
    /// survives the split). First-counterexample mode only.
    pub contract_box: bool,
    /// Contract only for networks with at most this many inputs (the LPs grow with `n` while
    /// the benefit shrinks).
    pub contract_max_inputs: usize,
    /// Bisect the input box this many levels (dropping halves the over-approximation excludes)
    /// before splitting ReLUs; first-counterexample mode, networks with at most
    /// `input_split_max_inputs` inputs.
    pub input_split_depth: usize,
    pub input_split_max_inputs: usize,
    /// Input splitting levels in all-regions mode, for at most
    /// `input_split_max_inputs_all_regions` free (not fixed to a point) inputs. Leaf regions are
    /// then cut at the split boxes' faces: more, smaller regions with the same activation
    /// patterns. Halves that hold no unsafe point are dropped before any ReLU is split, which is
    /// what lets the search reach the unsafe regions of large networks (25-256-256-3) at all.
    /// Every leaf then reports the whole activation region of its pattern (one phase row per
    /// neuron), so leaves merged by pattern (as `nnv::poly` does) cover all pieces. Off by
    /// Applied only to networks with at least `input_split_min_relus_all_regions` ReLU neurons:
    /// on small networks the extra leaves cost more than the splitting saves (the
    /// `poly_soundness` tests take 28 s instead of 0.6 s, the improved ABZ network 16-16 gets
    /// slower), while 12 levels let the first ABZ network (25-256-256-3, two-car spec) finish
    /// its engine phase in about 2 minutes, where without them it reaches no unsafe leaf.
    pub input_split_depth_all_regions: usize,
    pub input_split_max_inputs_all_regions: usize,
    pub input_split_min_relus_all_regions: usize,
    /// Simulate this many random inputs (plus the box centre) before the search and check them
    /// exactly; finds easy counterexamples without any LP (first-counterexample mode only).
    pub sample_first: usize,
    /// After sampling (first-counterexample mode), run sign-gradient descent on the unsafe
    /// violation from this many of the best samples, for `attack_steps` steps each.
    pub attack_restarts: usize,
    pub attack_steps: usize,
    /// When a leaf witness fails the exact re-check, look for a maximally interior point of the
    /// unsafe part (one more LP) and re-check that.
    pub interior_witness: bool,
    /// Prune or fix a neuron by an LP only when the LP's multipliers prove it exactly (see
    /// `certify`); otherwise the branch is kept. For an LP backend without multipliers the
    /// dense simplex re-solves the LP to get them. Also re-checks every prune of the
    /// over-approximation with rigorously rounded back-substitution bounds before taking it.
    pub certify: bool,
    /// When recording a certificate (or looking for a first counterexample): refute a leaf the
    /// float LP leaves feasible (typically nearly tied outputs) by an exact rational simplex
    /// over its exact rows, seeded with the rows the float LP found decisive. On the improved
    /// ABZ network's all-regions certificate run it refutes 210 leaves in the engine (which the
    /// exact decisions would otherwise refute, uncertified): 21.8 s instead of 18.8 s (42 s
    /// before the seeding).
    pub exact_leaves: bool,
    /// Relative margin for floating-point decisions: a neuron is fixed or a set pruned only when
    /// the float computation clears this margin.
    pub tolerance: f64,
    /// Largest number of DNF conjunctions of the unsafe set that is accepted.
    pub dnf_limit: usize,
}

impl Default for Settings {
    fn default() -> Self {
        Settings {
            interval_fix: true,
            witness_one_sided: true,
            point_pool: 8,
            dual_pool: 4,
            overapprox: true,
            overapprox_every_split: true,
            backsub_bounds: true,
            overapprox_lp: true,
            overapprox_point_skip: true,
            lp_project_narrow: true,
            contract_box: true,
            contract_max_inputs: 12,
            input_split_depth: 12,
            input_split_max_inputs: 8,
            input_split_depth_all_regions: 12,
            input_split_max_inputs_all_regions: 25,
            input_split_min_relus_all_regions: 128,
            split_by_score: true,
            sample_first: 64,
            attack_restarts: 6,
            attack_steps: 30,
            interior_witness: true,
            certify: true,
            exact_leaves: true,
            tolerance: 1e-7,
            dnf_limit: 100_000,
        }
    }
}

impl Settings {
    /// Parses a comma-separated list of `name=value` overrides, e.g.
    /// `overapprox=false,sample_first=0` (the `--setting` CLI option).
    pub fn apply_overrides(&mut self, text: &str) -> Result<(), String> {
        for item in text.split(',').map(str::trim).filter(|s| !s.is_empty()) {
            let (k, v) = item
                .split_once('=')
                .ok_or_else(|| format!("setting `{item}` is not of the form name=value"))?;
            let count = || {
                v.parse::<usize>()
                    .map_err(|_| format!("setting `{k}` needs a count, got `{v}`"))
            };
            let b = || {
                v.parse::<bool>()
                    .map_err(|_| format!("setting `{k}` needs true or false, got `{v}`"))
            };
            match k {
                "interval_fix" => self.interval_fix = b()?,
                "witness_one_sided" => self.witness_one_sided = b()?,
                "overapprox" => self.overapprox = b()?,
                "overapprox_every_split" => self.overapprox_every_split = b()?,
                "overapprox_lp" => self.overapprox_lp = b()?,
                "overapprox_point_skip" => self.overapprox_point_skip = b()?,
                "lp_project_narrow" => self.lp_project_narrow = b()?,
                "backsub_bounds" => self.backsub_bounds = b()?,
                "contract_box" => self.contract_box = b()?,
                "split_by_score" => self.split_by_score = b()?,
                "interior_witness" => self.interior_witness = b()?,
                "certify" => self.certify = b()?,
                "exact_leaves" => self.exact_leaves = b()?,
                "point_pool" => self.point_pool = count()?,
                "input_split_depth" => self.input_split_depth = count()?,
                "input_split_depth_all_regions" => self.input_split_depth_all_regions = count()?,
                "input_split_max_inputs_all_regions" => {
                    self.input_split_max_inputs_all_regions = count()?
                }
                "input_split_min_relus_all_regions" => {
                    self.input_split_min_relus_all_regions = count()?
                }
                "input_split_max_inputs" => self.input_split_max_inputs = count()?,
                "dual_pool" => self.dual_pool = count()?,
                "sample_first" => self.sample_first = count()?,
                "tolerance" => {
                    self.tolerance = v
                        .parse::<f64>()
                        .ok()
                        .filter(|t| t.is_finite() && *t >= 0.0)
                        .ok_or_else(|| {
                            format!("setting `{k}` needs a non-negative number, got `{v}`")
                        })?
                }
                "contract_max_inputs" => self.contract_max_inputs = count()?,
                "attack_restarts" => self.attack_restarts = count()?,
                "attack_steps" => self.attack_steps = count()?,
                "dnf_limit" => self.dnf_limit = count()?,
                _ => return Err(format!("unknown setting `{k}`")),
            }
        }
        Ok(())
    }
}
