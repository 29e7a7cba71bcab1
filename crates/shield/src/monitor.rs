//! The NN controller monitor, specialised per action, evaluated in intervals.

use logic::ast::{CmpOp, Formula, Program, Term};
use logic::eval::{eval_formula_interval, Tri};
use logic::interval::Interval;
use logic::{Entry, Rational};
use modelplex::{bound_vars, synthesize, MonitorKind};
use std::collections::BTreeMap;

/// The dL constants the monitor is instantiated with.
#[derive(Clone, Copy, Debug, PartialEq, serde::Serialize)]
pub struct MonitorConstants {
    pub v_max: f64,
    pub t: f64,
    pub l: f64,
    pub a_max: f64,
    pub a_min: f64,
    pub b_max: f64,
    pub b_min: f64,
}

impl MonitorConstants {
    /// The paper's constants (V=40, T=1, L=5, Amax=Amin=5, Bmax=5) with the given Bmin.
    pub fn paper(b_min: f64) -> Self {
        MonitorConstants {
            v_max: 40.0,
            t: 1.0,
            l: 5.0,
            a_max: 5.0,
            a_min: 5.0,
            b_max: 5.0,
            b_min,
        }
    }

    fn map(&self) -> Result<BTreeMap<String, Term>, MonitorBuildError> {
        let mut m = BTreeMap::new();
        for (k, v) in [
            ("V", self.v_max),
            ("T", self.t),
            ("L", self.l),
            ("Amax", self.a_max),
            ("Amin", self.a_min),
            ("Bmax", self.b_max),
            ("Bmin", self.b_min),
        ] {
            let r = Rational::from_float(v)
                .ok_or_else(|| MonitorBuildError(format!("constant {k} = {v} is not finite")))?;
            m.insert(k.to_string(), Term::Number(r));
        }
        Ok(m)
    }
}

#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[error("cannot build the action monitor: {0}")]
pub struct MonitorBuildError(pub String);

/// The physical state the monitor reads, as intervals enclosing the exact values (the
/// observation is float32; de-normalising it in f64 rounds, so every product is enclosed).
#[derive(Clone, Copy, Debug)]
pub struct PhysicalState {
    pub xf: Interval,
    pub vf: Interval,
    pub xl: Interval,
    pub vl: Interval,
}

impl PhysicalState {
    /// The ego (row 0) and the car in row 1 of the normalised Kinematics observation:
    /// `xf = 200 x0`, `vf = 80 v0`, `xl = 200 (x1 + x0)`, `vl = 80 (v1 + v0)` (the NCubeV
    /// de-normalisation of the paper's specification). `None` if row 1 is absent.
    pub fn from_observation(obs: &[f32; 25]) -> Option<Self> {
        if obs[5] == 0.0 {
            return None;
        }
        Self::denormalised(obs, |x: f32| Interval::point(x as f64))
    }

    /// The de-normalisation of the ego's and row 1's x and v, each observation value read as
    /// the interval `read` gives.
    fn denormalised(obs: &[f32; 25], read: impl Fn(f32) -> Option<Interval>) -> Option<Self> {
        let (x0, v0, x1, v1) = (read(obs[1])?, read(obs[3])?, read(obs[6])?, read(obs[8])?);
        let c200 = Interval::point(200.0)?;
        let c80 = Interval::point(80.0)?;
        Some(PhysicalState {
            xf: c200.mul(&x0),
            vf: c80.mul(&v0),
            xl: c200.mul(&x1.add(&x0)),
            vl: c80.mul(&v1.add(&v0)),
        })
    }

    /// [`Self::from_observation`] widened by one `f32` step on each side of every observation
    /// value: highway-env computes the normalised observation in `f64` and rounds it to `f32`,
    /// so the simulator's own state lies within this enclosure (one step covers the rounding to
    /// nearest and the `f64` division before it). A clipped observation (a car beyond 200 m)
    /// only hides a larger gap, which is the safe side for every condition the monitor checks.
    pub fn enclosing_observation(obs: &[f32; 25]) -> Option<Self> {
        if obs[5] == 0.0 {
            return None;
        }
        Self::denormalised(obs, |x: f32| {
            Interval::new(f32_step_down(x) as f64, f32_step_up(x) as f64)
        })
    }

    /// The state in the shifted coordinates `y = x + (dt/2)·v` (see [`EulerMargin`]).
    fn shifted(&self, half_dt: &Interval) -> Self {
        PhysicalState {
            xf: self.xf.add(&half_dt.mul(&self.vf)),
            vf: self.vf,
            xl: self.xl.add(&half_dt.mul(&self.vl)),
            vl: self.vl,
        }
    }

    /// The valuation of the four observed variables (no allocation: evaluation runs per step).
    fn value(&self, name: &str) -> Option<Interval> {
        match name {
            "xf" => Some(self.xf),
            "vf" => Some(self.vf),
            "xl" => Some(self.xl),
            "vl" => Some(self.vl),
            _ => None,
        }
    }
}

fn f32_step_up(x: f32) -> f32 {
    if x.is_nan() || x == f32::INFINITY {
        return x;
    }
    if x == 0.0 {
        return f32::from_bits(1);
    }
    let b = x.to_bits();
    f32::from_bits(if x > 0.0 { b + 1 } else { b - 1 })
}

fn f32_step_down(x: f32) -> f32 {
    -f32_step_up(-x)
}

/// The simulator's explicit Euler integration, covered by a margin (issue 16 §3, option (b)).
///
/// highway-env moves every car per frame by `x += v·dt; v += a·dt` (`dt = 1/f`, the old speed
/// first). In the shifted coordinate `y = x + (dt/2)·v` one frame is *exactly* the dL plant's
/// solution for duration `dt` with the frame's acceleration (lemma "Euler frame is the plant in
/// shifted coordinates" of `models/highway/euler-margin.kyx`, proved by `dlguard prove`), so the
/// continuous model's theorems, which let the other car change its acceleration at any time,
/// hold for the shifted state at every frame. The simulator's gap differs from the shifted gap
/// by `(dt/2)·(vl - vf)` and, when the ego's soft speed floor lets it dip below 0, by at most
/// `Bmax·dt²/2` more (lemmas "Euler margin covers the shift" and "Euler stop stays behind the
/// model's stop"). The monitor therefore evaluates the model's conditions on the shifted state
/// with the car length `L + δ`, `δ = (dt/2)·(vhi - vlo) + Bmax·dt²/2` for speeds in
/// `[vlo, vhi]` (the invariant's speed bounds).
///
/// What is argued, not proved: that the simulator's per-frame accelerations stay within the
/// model's (the ego's commanded acceleration, the braking traffic's -5 or its clamp at the
/// minimum speed; an IDM car can brake at up to -6 m/s², harder than the model's Bmax = 5);
/// see BENCHMARKS.md, "The Euler gap closed by a proved margin".
#[derive(Clone, Debug, PartialEq)]
pub struct EulerMargin {
    pub sim_freq: u32,
    /// `δ`, exact.
    pub delta: Rational,
    /// `dt/2` enclosed.
    half_dt: Interval,
}

impl EulerMargin {
    /// The margin at `sim_freq` frames per second for speeds in `speeds` and braking up to
    /// `b_max`.
    pub fn new(sim_freq: u32, speeds: (f64, f64), b_max: f64) -> Result<Self, MonitorBuildError> {
        let exact = |x: f64| {
            Rational::from_float(x).ok_or_else(|| MonitorBuildError(format!("{x} is not finite")))
        };
        if sim_freq == 0 {
            return Err(MonitorBuildError(
                "the simulation frequency must be positive".into(),
            ));
        }
        let dt = Rational::new(1.into(), i64::from(sim_freq).into());
        let two = Rational::from_integer(2.into());
        let spread = exact(speeds.1)? - exact(speeds.0)?;
        let delta = &dt / &two * spread + exact(b_max)? * &dt * &dt / &two;
        let half_dt = Interval::from_rational(&(&dt / &two));
        Ok(EulerMargin {
            sim_freq,
            delta,
            half_dt,
        })
    }
}

/// The ModelPlex controller monitor of `NNctrl`, one residual formula per action over
/// `xf, vf, xl, vl`, plus the invariant region in which the proof applies.
#[derive(Clone, Debug)]
pub struct ActionMonitor {
    /// `allowed[a]`: the monitor with the outputs set so that action `a` wins the argmax, the
    /// acceleration the software sets for it, the clock bookkeeping and the constants substituted.
    pub allowed: [Formula; 3],
    /// The (simplified) loop invariant over the observation: `0 <= v <= V`, `xf + L <= xl`, Hback.
    pub invariant: Formula,
    pub constants: MonitorConstants,
    /// With a margin for the simulator's Euler integration, the conditions hold for the
    /// simulator's frames, not only for the continuous plant ([`EulerMargin`]).
    pub euler: Option<EulerMargin>,
}

/// Accelerations the software sets per action for the monitor: brake at the dL minimum
/// braking `-Bmin` (any value in `[-Bmax, -Bmin]` is admissible), idle 0, accelerate `Amax`.
fn action_acceleration(a: usize, c: &MonitorConstants) -> f64 {
    [-c.b_min, 0.0, c.a_max][a]
}

impl ActionMonitor {
    /// Synthesises the monitor from `entry` (which must define `NNctrl`), instantiated with `c`.
    /// `invariant_speeds` are the speed bounds of the invariant check, `[0, V]` in the model; the
    /// paper relaxes them (e.g. to `[-0.5, 40.5]`) because the simulator's soft speed clip
    /// overshoots both ends. That only moves the border of the region where the shield applies;
    /// the per-action monitor conditions are the model's.
    pub fn from_entry(
        entry: &Entry,
        c: MonitorConstants,
        invariant_speeds: (f64, f64),
    ) -> Result<Self, MonitorBuildError> {
        Self::build(entry, c, invariant_speeds, None)
    }

    /// [`Self::from_entry`] for the simulator's dynamics at `sim_freq` frames per second: the
    /// conditions on the shifted state with the car length `L + δ` ([`EulerMargin`]), the
    /// observation read as the enclosure of the simulator's state.
    pub fn from_entry_euler(
        entry: &Entry,
        c: MonitorConstants,
        invariant_speeds: (f64, f64),
        sim_freq: u32,
    ) -> Result<Self, MonitorBuildError> {
        let margin = EulerMargin::new(sim_freq, invariant_speeds, c.b_max)?;
        Self::build(entry, c, invariant_speeds, Some(margin))
    }

    fn build(
        entry: &Entry,
        c: MonitorConstants,
        invariant_speeds: (f64, f64),
        euler: Option<EulerMargin>,
    ) -> Result<Self, MonitorBuildError> {
        let err = |e: String| MonitorBuildError(e);
        let prog = entry
            .expand_program(&Program::Const("NNctrl".into()))
            .map_err(|d| err(d.to_string()))?;
        let vars: Vec<String> = bound_vars(&prog).into_iter().collect();
        let m =
            synthesize(&prog, &vars, MonitorKind::Controller).map_err(|e| err(e.to_string()))?;
        let mut consts = c.map()?;
        if let Some(e) = &euler {
            let l = Rational::from_float(c.l)
                .ok_or_else(|| err(format!("constant L = {} is not finite", c.l)))?;
            consts.insert("L".into(), Term::Number(l + e.delta.clone()));
        }
        let num = |x: f64| {
            Rational::from_float(x)
                .map(Term::Number)
                .ok_or_else(|| err(format!("{x} is not finite")))
        };
        let mut allowed = Vec::new();
        for a in 0..3 {
            let mut s = consts.clone();
            for (k, name) in ["y1post", "y2post", "y3post"].iter().enumerate() {
                s.insert(name.to_string(), Term::int(i64::from(k == a)));
            }
            s.insert("afpost".into(), num(action_acceleration(a, &c))?);
            // The software sets t0 := t; the monitor only compares them.
            s.insert("t".into(), Term::int(0));
            s.insert("t0post".into(), Term::int(0));
            allowed.push(specialise(&m.formula, &s)?);
        }
        // The invariant in the observed variables: speed bounds & Hback(xf, vf, xl, vl).
        let (lo, hi) = invariant_speeds;
        let (lo, hi) = (num(lo)?, num(hi)?);
        let bound = |v: &str| {
            Formula::And(
                Box::new(Formula::Cmp(CmpOp::Le, lo.clone(), Term::var(v))),
                Box::new(Formula::Cmp(CmpOp::Le, Term::var(v), hi.clone())),
            )
        };
        let hback = entry
            .expand_formula(&Formula::Pred(
                "Hback".into(),
                Some(["xf", "vf", "xl", "vl"].map(Term::var).to_vec()),
            ))
            .map_err(|d| err(d.to_string()))?;
        let inv = Formula::And(
            Box::new(Formula::And(Box::new(bound("vf")), Box::new(bound("vl")))),
            Box::new(hback),
        );
        let inv_consts = consts;
        let invariant = specialise(&inv, &inv_consts)?;
        Ok(ActionMonitor {
            allowed: allowed.try_into().expect("three actions"),
            invariant,
            constants: c,
            euler,
        })
    }

    /// The state the monitor judges for an observation: the observation's physical values, or
    /// with an [`EulerMargin`] the shifted enclosure of the simulator's state. `None` when the
    /// car ahead is absent.
    pub fn observe(&self, obs: &[f32; 25]) -> Option<PhysicalState> {
        match &self.euler {
            None => PhysicalState::from_observation(obs),
            Some(e) => PhysicalState::enclosing_observation(obs).map(|s| s.shifted(&e.half_dt)),
        }
    }

    /// Is `action` definitely allowed in `state`? Undecided (rounding) counts as not allowed.
    pub fn allows(&self, action: usize, state: &PhysicalState) -> bool {
        matches!(
            eval_formula_interval(&self.allowed[action], &|n: &str| state.value(n)),
            Ok(Tri::True)
        )
    }

    /// Is the state definitely inside the invariant region where the proof applies?
    pub fn inside_invariant(&self, state: &PhysicalState) -> bool {
        matches!(
            eval_formula_interval(&self.invariant, &|n: &str| state.value(n)),
            Ok(Tri::True)
        )
    }
}

fn specialise(f: &Formula, s: &BTreeMap<String, Term>) -> Result<Formula, MonitorBuildError> {
    let sub = logic::subst::Subst {
        vars: s.iter().map(|(k, v)| (k.clone(), v.clone())).collect(),
        ..Default::default()
    };
    let g = logic::subst::subst_formula(f, &sub)
        .map_err(|c| MonitorBuildError(format!("substitution clash on {}", c.var)))?;
    let g = modelplex::simplify::simplify(g);
    let free = modelplex::free_vars(&g);
    if let Some(v) = free
        .iter()
        .find(|v| !["xf", "vf", "xl", "vl"].contains(&v.as_str()))
    {
        return Err(MonitorBuildError(format!(
            "the specialised monitor still mentions `{v}`"
        )));
    }
    Ok(g)
}
