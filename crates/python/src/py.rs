//! The PyO3 module `dlguard._dlguard` (feature `python`): thin classes over the glue. Every
//! method converts its arguments, releases the GIL while Rust works (`Python::detach`), catches
//! panics ([`crate::error::catch`]) and raises `TypeError` / `ValueError` / `RuntimeError` with
//! the glue's message. The Python package (`python/dlguard`) wraps these in gymnasium classes.

use crate::error::catch;
use crate::guard::{Guard as RustGuard, Model};
use crate::requests::{self, Property, VerifyRequest};
use crate::single::{action_index, observation_seed, ActionValue, Single};
use crate::vector::{Buffers, VectorEnv as RustVectorEnv};
use crate::{presets, ErrorKind, GlueError};
use highway::{EnvConfig, Observation, StepResult};
use numpy::{PyArray1, PyArray2, PyArray3, PyArrayMethods, PyReadonlyArray1};
use pyo3::exceptions::{PyRuntimeError, PyTypeError, PyValueError};
use pyo3::prelude::*;
use pyo3::types::{PyBool, PyDict, PyFloat, PyInt, PyList, PyString, PyTuple};
use serde_json::Value;

fn raise(e: GlueError) -> PyErr {
    match e.kind {
        ErrorKind::Type => PyTypeError::new_err(e.message),
        ErrorKind::Value => PyValueError::new_err(e.message),
        ErrorKind::Runtime => PyRuntimeError::new_err(e.message),
    }
}

/// A Python config value as JSON, naming the key where a value cannot be one (a non-finite
/// float is refused here with the dict reader's wording, since JSON has no NaN).
fn to_json(obj: &Bound<'_, PyAny>, key: &str) -> Result<Value, GlueError> {
    let bad = |what: String| {
        GlueError::value(format!("invalid environment configuration: {key}: {what}"))
    };
    if obj.is_none() {
        return Ok(Value::Null);
    }
    let numpy_bool = obj
        .get_type()
        .name()
        .is_ok_and(|n| n == "bool_" || n == "bool");
    if obj.is_instance_of::<PyBool>() || numpy_bool {
        return obj
            .is_truthy()
            .map(Value::Bool)
            .map_err(|e| bad(e.to_string()));
    }
    let is_float = obj.is_instance_of::<PyFloat>();
    if obj.is_instance_of::<PyInt>() || (obj.hasattr("__index__").unwrap_or(false) && !is_float) {
        if let Ok(i) = obj.extract::<i64>() {
            return Ok(Value::from(i));
        }
        if let Ok(u) = obj.extract::<u64>() {
            return Ok(Value::from(u));
        }
    }
    if let Ok(s) = obj.cast::<PyString>() {
        return Ok(Value::String(s.to_string()));
    }
    if let Ok(d) = obj.cast::<PyDict>() {
        let mut m = serde_json::Map::new();
        for (k, v) in d.iter() {
            let k: String = k
                .extract()
                .map_err(|_| bad(format!("keys must be strings, got {k}")))?;
            let sub = if key == "config" {
                k.clone()
            } else {
                format!("{key}.{k}")
            };
            m.insert(k, to_json(&v, &sub)?);
        }
        return Ok(Value::Object(m));
    }
    let has_tolist = obj.hasattr("tolist").unwrap_or(false) && !is_float;
    if obj.is_instance_of::<PyList>() || obj.is_instance_of::<PyTuple>() || has_tolist {
        let seq = if has_tolist {
            obj.call_method0("tolist").map_err(|e| bad(e.to_string()))?
        } else {
            obj.clone()
        };
        if seq.is_instance_of::<PyList>() || seq.is_instance_of::<PyTuple>() {
            let mut out = Vec::new();
            for item in seq.try_iter().map_err(|e| bad(e.to_string()))? {
                out.push(to_json(&item.map_err(|e| bad(e.to_string()))?, key)?);
            }
            return Ok(Value::Array(out));
        }
        return to_json(&seq, key);
    }
    if let Ok(x) = obj.extract::<f64>() {
        return serde_json::Number::from_f64(x)
            .map(Value::Number)
            .ok_or_else(|| bad(format!("{x} is not a finite number")));
    }
    let ty = obj
        .get_type()
        .name()
        .map(|n| n.to_string())
        .unwrap_or_else(|_| "object".into());
    Err(bad(format!("unsupported value of type {ty}")))
}

fn config(preset: &str, config: Option<&Bound<'_, PyAny>>) -> Result<EnvConfig, GlueError> {
    let dict = match config {
        Some(c) if !c.is_none() => Some(to_json(c, "config")?),
        _ => None,
    };
    presets::config_for(preset, dict.as_ref())
}

fn classify(obj: &Bound<'_, PyAny>) -> ActionValue {
    if !obj.is_instance_of::<PyFloat>() {
        if let Ok(i) = obj.extract::<i128>() {
            return ActionValue::Int(i);
        }
    }
    if let Ok(x) = obj.extract::<f64>() {
        return ActionValue::Float(x);
    }
    // A one-element array of an integer type, as some agents return.
    if let Ok(item) = obj.call_method0("item") {
        if !item.is(obj) {
            return classify(&item);
        }
    }
    ActionValue::Other(
        obj.get_type()
            .name()
            .map(|n| n.to_string())
            .unwrap_or_else(|_| "object".into()),
    )
}

fn obs_array<'py>(py: Python<'py>, obs: &Observation) -> Bound<'py, PyArray2<f32>> {
    let a = unsafe { PyArray2::<f32>::new(py, [5, 5], false) };
    // A fresh C-contiguous array nobody else holds.
    unsafe { a.as_slice_mut() }
        .expect("contiguous")
        .copy_from_slice(obs);
    a
}

fn info<'py>(py: Python<'py>, r: &StepResult) -> PyResult<Bound<'py, PyDict>> {
    let d = PyDict::new(py);
    d.set_item("speed", r.info.speed)?;
    d.set_item("crashed", r.info.crashed)?;
    d.set_item("action", r.info.action)?;
    let rw = PyDict::new(py);
    rw.set_item("collision_reward", r.info.rewards.collision_reward)?;
    rw.set_item("right_lane_reward", r.info.rewards.right_lane_reward)?;
    rw.set_item("high_speed_reward", r.info.rewards.high_speed_reward)?;
    rw.set_item("on_road_reward", r.info.rewards.on_road_reward)?;
    d.set_item("rewards", rw)?;
    Ok(d)
}

fn seed_of(seed: Option<&Bound<'_, PyAny>>) -> Result<Option<u64>, GlueError> {
    match seed {
        None => Ok(None),
        Some(s) if s.is_none() => Ok(None),
        Some(s) => match classify(s) {
            ActionValue::Int(i) if (0..=u64::MAX as i128).contains(&i) => Ok(Some(i as u64)),
            ActionValue::Int(i) => Err(GlueError::value(format!(
                "seed must be a non-negative integer below 2**64, got {i}"
            ))),
            _ => Err(GlueError::type_error("seed must be an integer or None")),
        },
    }
}

fn floats(obj: &Bound<'_, PyAny>, what: &str) -> Result<Vec<f64>, GlueError> {
    let seq = if obj.hasattr("tolist").unwrap_or(false) {
        obj.call_method0("tolist")
            .map_err(|e| GlueError::type_error(e.to_string()))?
    } else {
        obj.clone()
    };
    let mut out = Vec::new();
    let iter = seq
        .try_iter()
        .map_err(|_| GlueError::type_error(format!("{what} must be a sequence of numbers")))?;
    for item in iter {
        let item = item.map_err(|e| GlueError::type_error(e.to_string()))?;
        if item.is_instance_of::<PyList>() || item.is_instance_of::<PyTuple>() {
            out.extend(floats(&item, what)?);
        } else {
            out.push(item.extract::<f64>().map_err(|_| {
                GlueError::type_error(format!("{what} must be a sequence of numbers"))
            })?);
        }
    }
    Ok(out)
}

/// One highway environment (`dlguard.HighwayEnv` wraps it).
#[pyclass(module = "dlguard._dlguard")]
pub struct Env {
    inner: Single,
}

#[pymethods]
impl Env {
    #[new]
    #[pyo3(signature = (preset = "dlguard/Highway-v0", config = None))]
    fn new(preset: &str, config: Option<&Bound<'_, PyAny>>) -> PyResult<Self> {
        let cfg = self::config(preset, config).map_err(raise)?;
        Ok(Env {
            inner: Single::new(cfg).map_err(raise)?,
        })
    }

    #[getter]
    fn n_actions(&self) -> usize {
        self.inner.n_actions()
    }

    /// The simulator configuration as JSON (the `config` of `dlguard sim trace --format json`).
    fn config_json(&self) -> String {
        serde_json::to_string(self.inner.env().config()).expect("serialises")
    }

    /// `reset(seed, observation)` -> the 5x5 observation.
    #[pyo3(signature = (seed = None, observation = None))]
    fn reset<'py>(
        &mut self,
        py: Python<'py>,
        seed: Option<&Bound<'py, PyAny>>,
        observation: Option<&Bound<'py, PyAny>>,
    ) -> PyResult<Bound<'py, PyArray2<f32>>> {
        let seed = seed_of(seed).map_err(raise)?;
        let obs = match observation {
            Some(o) if !o.is_none() => Some(
                floats(o, "the observation seed")
                    .and_then(|v| observation_seed(&v))
                    .map_err(raise)?,
            ),
            _ => None,
        };
        let inner = &mut self.inner;
        let first = py
            .detach(|| catch(|| inner.reset(seed, obs.as_ref())))
            .map_err(raise)?;
        Ok(obs_array(py, &first))
    }

    /// `step(action)` -> `(obs, reward, terminated, truncated, info)`.
    #[allow(clippy::type_complexity)]
    fn step<'py>(
        &mut self,
        py: Python<'py>,
        action: &Bound<'py, PyAny>,
    ) -> PyResult<(
        Bound<'py, PyArray2<f32>>,
        f64,
        bool,
        bool,
        Bound<'py, PyDict>,
    )> {
        let a = action_index(&classify(action), self.inner.n_actions()).map_err(raise)?;
        let inner = &mut self.inner;
        let r = py.detach(|| catch(|| inner.step(a))).map_err(raise)?;
        Ok((
            obs_array(py, &r.obs),
            r.reward,
            r.terminated,
            r.truncated,
            info(py, &r)?,
        ))
    }

    /// The cars as `(x, v, crashed)`, the ego first (for rendering).
    fn cars(&self) -> Vec<(f64, f64, bool)> {
        self.inner
            .env()
            .cars()
            .iter()
            .map(|c| (c.x, c.v, c.crashed))
            .collect()
    }

    #[getter]
    fn time(&self) -> f64 {
        self.inner.env().time()
    }
}

/// N environments stepped in Rust across threads into preallocated numpy buffers.
#[pyclass(module = "dlguard._dlguard")]
pub struct VectorEnv {
    inner: RustVectorEnv,
    obs: Py<PyArray3<f32>>,
    reward: Py<PyArray1<f64>>,
    terminated: Py<PyArray1<bool>>,
    truncated: Py<PyArray1<bool>>,
    speed: Py<PyArray1<f64>>,
    crashed: Py<PyArray1<bool>>,
    reset: Py<PyArray1<bool>>,
    final_obs: Py<PyArray3<f32>>,
}

#[pymethods]
impl VectorEnv {
    #[new]
    #[pyo3(signature = (num_envs, preset = "dlguard/Highway-v0", config = None, threads = 0, same_step = false))]
    fn new(
        py: Python<'_>,
        num_envs: usize,
        preset: &str,
        config: Option<&Bound<'_, PyAny>>,
        threads: usize,
        same_step: bool,
    ) -> PyResult<Self> {
        let cfg = self::config(preset, config).map_err(raise)?;
        let mut inner = RustVectorEnv::new(&cfg, num_envs, threads).map_err(raise)?;
        inner.set_same_step_autoreset(same_step);
        let n = num_envs;
        Ok(VectorEnv {
            inner,
            obs: PyArray3::zeros(py, [n, 5, 5], false).unbind(),
            reward: PyArray1::zeros(py, n, false).unbind(),
            terminated: PyArray1::zeros(py, n, false).unbind(),
            truncated: PyArray1::zeros(py, n, false).unbind(),
            speed: PyArray1::zeros(py, n, false).unbind(),
            crashed: PyArray1::zeros(py, n, false).unbind(),
            reset: PyArray1::zeros(py, n, false).unbind(),
            final_obs: PyArray3::zeros(py, [n, 5, 5], false).unbind(),
        })
    }

    #[getter]
    fn num_envs(&self) -> usize {
        self.inner.num_envs()
    }
    #[getter]
    fn threads(&self) -> usize {
        self.inner.threads()
    }
    #[getter]
    fn n_actions(&self) -> usize {
        self.inner.n_actions()
    }

    /// The buffers every step writes into: `(obs, reward, terminated, truncated, speed,
    /// crashed, reset, final_obs)`.
    #[allow(clippy::type_complexity)]
    fn buffers<'py>(
        &self,
        py: Python<'py>,
    ) -> (
        Bound<'py, PyArray3<f32>>,
        Bound<'py, PyArray1<f64>>,
        Bound<'py, PyArray1<bool>>,
        Bound<'py, PyArray1<bool>>,
        Bound<'py, PyArray1<f64>>,
        Bound<'py, PyArray1<bool>>,
        Bound<'py, PyArray1<bool>>,
        Bound<'py, PyArray3<f32>>,
    ) {
        (
            self.obs.bind(py).clone(),
            self.reward.bind(py).clone(),
            self.terminated.bind(py).clone(),
            self.truncated.bind(py).clone(),
            self.speed.bind(py).clone(),
            self.crashed.bind(py).clone(),
            self.reset.bind(py).clone(),
            self.final_obs.bind(py).clone(),
        )
    }

    /// Resets every environment into the observation buffer (seeds: one per environment).
    #[pyo3(signature = (seeds = None))]
    fn reset_all(&mut self, py: Python<'_>, seeds: Option<Vec<u64>>) -> PyResult<()> {
        let obs = self.obs.bind(py);
        // The buffer is ours; Python only reads it between calls.
        let obs =
            unsafe { obs.as_slice_mut() }.map_err(|e| PyRuntimeError::new_err(e.to_string()))?;
        let inner = &mut self.inner;
        py.detach(|| catch(|| inner.reset(seeds.as_deref(), obs)))
            .map_err(raise)
    }

    /// One step of every environment into the buffers (actions: int64, one per environment).
    fn step(&mut self, py: Python<'_>, actions: PyReadonlyArray1<'_, i64>) -> PyResult<()> {
        let acts: Vec<i64> = match actions.as_slice() {
            Ok(s) => s.to_vec(),
            Err(_) => actions.as_array().iter().copied().collect(),
        };
        drop(actions);
        let fail = |e: numpy::AsSliceError| PyRuntimeError::new_err(e.to_string());
        let (o, r, t, u) = (
            self.obs.bind(py),
            self.reward.bind(py),
            self.terminated.bind(py),
            self.truncated.bind(py),
        );
        let (v, c, z) = (
            self.speed.bind(py),
            self.crashed.bind(py),
            self.reset.bind(py),
        );
        let f = self.final_obs.bind(py);
        // The buffers are ours; Python only reads them between calls.
        let out = unsafe {
            Buffers {
                obs: o.as_slice_mut().map_err(fail)?,
                reward: r.as_slice_mut().map_err(fail)?,
                terminated: t.as_slice_mut().map_err(fail)?,
                truncated: u.as_slice_mut().map_err(fail)?,
                speed: v.as_slice_mut().map_err(fail)?,
                crashed: c.as_slice_mut().map_err(fail)?,
                reset: z.as_slice_mut().map_err(fail)?,
                final_obs: f.as_slice_mut().map_err(fail)?,
            }
        };
        let inner = &mut self.inner;
        py.detach(|| catch(|| inner.step(&acts, out)))
            .map_err(raise)
    }
}

/// The shield or the monitor (`dlguard.ShieldWrapper` / `MonitorWrapper` use it).
#[pyclass(module = "dlguard._dlguard")]
pub struct Guard {
    inner: RustGuard,
}

fn obs25(obs: &Bound<'_, PyAny>) -> Result<Observation, GlueError> {
    let v = floats(obs, "the observation")?;
    if v.len() != 25 {
        return Err(GlueError::value(format!(
            "the observation must have 25 values (5x5), got {}",
            v.len()
        )));
    }
    let mut o = [0f32; 25];
    for (d, s) in o.iter_mut().zip(&v) {
        *d = *s as f32;
    }
    Ok(o)
}

#[pymethods]
impl Guard {
    #[new]
    #[pyo3(signature = (kind, model = "bundled", bmin = 5.0, invariant_speeds = (-0.5, 40.5), euler_margin = None))]
    fn new(
        py: Python<'_>,
        kind: &str,
        model: &str,
        bmin: f64,
        invariant_speeds: (f64, f64),
        euler_margin: Option<u32>,
    ) -> PyResult<Self> {
        let controller = match kind {
            "shield" => shield::Controller::Shield,
            "monitor" => shield::Controller::Monitor,
            other => {
                return Err(PyValueError::new_err(format!(
                    "kind must be \"shield\" or \"monitor\", got {other:?}"
                )))
            }
        };
        let model = if model == "bundled" {
            Model::Bundled
        } else {
            Model::Path(model.into())
        };
        let inner = py
            .detach(|| {
                catch(|| RustGuard::new(controller, &model, bmin, invariant_speeds, euler_margin))
            })
            .map_err(raise)?;
        Ok(Guard { inner })
    }

    /// `(action, intervened)` for the policy's action at `obs` (ranked by `q` when given).
    #[pyo3(signature = (action, obs, q = None))]
    fn decide(
        &self,
        action: &Bound<'_, PyAny>,
        obs: &Bound<'_, PyAny>,
        q: Option<(f64, f64, f64)>,
    ) -> PyResult<(usize, bool)> {
        let a = action_index(&classify(action), 3).map_err(raise)?;
        let o = obs25(obs).map_err(raise)?;
        let d =
            catch(|| Ok(self.inner.decide(a, &o, q.map(|(x, y, z)| [x, y, z])))).map_err(raise)?;
        Ok((d.action, d.intervened))
    }

    /// Which actions the monitor allows at `obs` (`None` without a car ahead).
    fn allowed(&self, obs: &Bound<'_, PyAny>) -> PyResult<Option<(bool, bool, bool)>> {
        let o = obs25(obs).map_err(raise)?;
        Ok(self.inner.allowed(&o).map(|a| (a[0], a[1], a[2])))
    }

    fn inside_invariant(&self, obs: &Bound<'_, PyAny>) -> PyResult<bool> {
        let o = obs25(obs).map_err(raise)?;
        Ok(self.inner.inside_invariant(&o))
    }
}

/// A Q-network over the 5x5 observation (`shield::QPolicy`: 25 inputs, 3 Q-values), the
/// policy `dlguard evaluate --net` runs.
#[pyclass(module = "dlguard._dlguard")]
pub struct Network {
    inner: shield::QPolicy,
}

#[pymethods]
impl Network {
    #[new]
    fn new(path: &str) -> PyResult<Self> {
        let net = nn::onnx::load(std::path::Path::new(path))
            .map_err(|e| PyValueError::new_err(format!("{path}: {e}")))?;
        let inner = shield::QPolicy::new(net).map_err(|e| PyValueError::new_err(e.to_string()))?;
        Ok(Network { inner })
    }

    /// The Q-values of brake, idle, accelerate at `obs`.
    fn q_values(&self, obs: &Bound<'_, PyAny>) -> PyResult<(f64, f64, f64)> {
        let o = obs25(obs).map_err(raise)?;
        let q = self.inner.q_values(&o);
        Ok((q[0], q[1], q[2]))
    }

    /// The greedy action (ties to the lowest speed, as `NNctrl`).
    fn act(&self, obs: &Bound<'_, PyAny>) -> PyResult<usize> {
        let o = obs25(obs).map_err(raise)?;
        Ok(shield::argmax_brake_first(&self.inner.q_values(&o)))
    }
}

fn opt_path(p: Option<String>) -> Option<std::path::PathBuf> {
    p.map(Into::into)
}

/// `verify(...)` -> `(json_text, regions_json_text, exit_code)`.
#[pyfunction]
#[pyo3(signature = (net, vnnlib = None, spec = None, fixed = None, mapping = None, all_regions = false, timeout = 3600.0, threads = 0, scores = false, setting = None, smt_timeout = 10.0, max_gap = 0.02, no_smt = false, shard = None))]
#[allow(clippy::too_many_arguments)]
fn verify(
    py: Python<'_>,
    net: String,
    vnnlib: Option<String>,
    spec: Option<String>,
    fixed: Option<String>,
    mapping: Option<String>,
    all_regions: bool,
    timeout: f64,
    threads: usize,
    scores: bool,
    setting: Option<String>,
    smt_timeout: f64,
    max_gap: f64,
    no_smt: bool,
    shard: Option<String>,
) -> PyResult<(String, String, i32)> {
    let property = match (vnnlib, spec) {
        (Some(_), Some(_)) => {
            return Err(PyValueError::new_err(
                "give either vnnlib or spec, not both (--vnnlib conflicts with --spec)",
            ))
        }
        (Some(v), None) => Property::VnnLib(v.into()),
        (None, Some(s)) => Property::Ncubev {
            spec: s.into(),
            fixed: opt_path(fixed),
            mapping: opt_path(mapping).ok_or_else(|| {
                PyValueError::new_err("--mapping is required with --spec/--spec-kyx")
            })?,
        },
        (None, None) => return Err(PyValueError::new_err(
            "a property is required (--vnnlib PROP.vnnlib, --spec FORMULA or --spec-kyx FILE.kyx)",
        )),
    };
    let req = VerifyRequest {
        all_regions,
        timeout,
        threads,
        scores,
        setting,
        smt_timeout,
        max_gap,
        no_smt,
        shard,
        ..VerifyRequest::new(net.into(), property)
    };
    let a = py
        .detach(|| catch(|| requests::verify(&req)))
        .map_err(raise)?;
    Ok((
        a.json.to_string(),
        Value::Array(a.regions).to_string(),
        a.exit_code,
    ))
}

/// `merge(parts)`: `parts` a list of `(json_text, regions_json_text)` of `verify(...,
/// shard="K/N")` answers -> `(json_text, regions_json_text, exit_code)` of the whole run.
#[pyfunction]
fn merge(py: Python<'_>, parts: Vec<(String, String)>) -> PyResult<(String, String, i32)> {
    py.detach(|| catch(|| requests::merge_texts(&parts)))
        .map_err(raise)
}

/// `prove(path, entries, timeout)` -> `(json_text, exit_code)`.
#[pyfunction]
#[pyo3(signature = (path = None, entries = Vec::new(), timeout = 30.0))]
fn prove(
    py: Python<'_>,
    path: Option<String>,
    entries: Vec<String>,
    timeout: f64,
) -> PyResult<(String, i32)> {
    let path = path
        .filter(|p| p != "bundled")
        .map(std::path::PathBuf::from);
    let a = py
        .detach(|| catch(|| requests::prove(path.as_deref(), &entries, timeout)))
        .map_err(raise)?;
    Ok((a.json.to_string(), a.exit_code))
}

/// The preset names.
#[pyfunction]
fn presets_list() -> Vec<&'static str> {
    presets::PRESETS.to_vec()
}

#[pymodule]
fn _dlguard(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add_class::<Env>()?;
    m.add_class::<VectorEnv>()?;
    m.add_class::<Guard>()?;
    m.add_class::<Network>()?;
    m.add_function(wrap_pyfunction!(verify, m)?)?;
    m.add_function(wrap_pyfunction!(merge, m)?)?;
    m.add_function(wrap_pyfunction!(prove, m)?)?;
    m.add_function(wrap_pyfunction!(presets_list, m)?)?;
    m.add("__version__", env!("CARGO_PKG_VERSION"))?;
    Ok(())
}
