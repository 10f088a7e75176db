//! The `swarmtrack._swarmtrack` extension module: scenarios, simulations,
//! the tracking solve and the environment core, in NumPy terms. The Python
//! package `swarmtrack` (python/swarmtrack) re-exports it and adds the
//! PettingZoo and Gymnasium environments on top.
//!
//! Conventions: every error of the caller's input raises
//! `swarmtrack.ConfigError` (a `ValueError`) whose `field` names the
//! offending field; Rust work runs with the GIL released; arrays are
//! float64 (int64 for indices, int8 for masks), row-major, agent-major.

use numpy::{IntoPyArray, PyArray1, PyArrayMethods, PyReadonlyArray1};
use pyo3::create_exception;
use pyo3::exceptions::{PyRuntimeError, PyValueError};
use pyo3::prelude::*;
use pyo3::types::{PyBool, PyDict, PyFloat, PyInt, PyList, PyString, PyTuple};
use std::sync::{Mutex, MutexGuard};
use swarmtrack_core::error::ConfigError as RustConfigError;
use swarmtrack_sim::{
    EnvOptions, Environment as RustEnvironment, RecordCollector, Scenario as RustScenario,
    Simulation as RustSimulation, StepRecord, library,
};

create_exception!(
    _swarmtrack,
    ConfigError,
    PyValueError,
    "Invalid input; `field` names the offending field (a dotted path such as `tracking.horizon`)."
);

/// The Python exception of a Rust `ConfigError`, with `field` set.
fn config_error(py: Python<'_>, e: RustConfigError) -> PyErr {
    let err = ConfigError::new_err(format!("{}: {}", e.field, e.message));
    // setting an attribute on a fresh exception object cannot fail
    let _ = err.value(py).setattr("field", e.field);
    err
}

fn field_error(py: Python<'_>, field: &str, message: impl Into<String>) -> PyErr {
    config_error(py, RustConfigError::new(field, message))
}

/// The object behind a lock (a Python object may be used from several
/// threads; one call at a time works on it).
fn locked<T>(m: &Mutex<T>) -> MutexGuard<'_, T> {
    // a panic inside Rust is a bug, not a state to refuse later calls for
    m.lock().unwrap_or_else(|poisoned| poisoned.into_inner())
}

// ---------------------------------------------------------------- values

/// A TOML value as a Python object (tables as dicts, arrays as lists).
fn toml_to_py<'py>(py: Python<'py>, v: &toml::Value) -> PyResult<Bound<'py, PyAny>> {
    Ok(match v {
        toml::Value::String(s) => PyString::new(py, s).into_any(),
        toml::Value::Integer(i) => i.into_pyobject(py)?.into_any(),
        toml::Value::Float(f) => PyFloat::new(py, *f).into_any(),
        toml::Value::Boolean(b) => PyBool::new(py, *b).to_owned().into_any(),
        toml::Value::Datetime(d) => PyString::new(py, &d.to_string()).into_any(),
        toml::Value::Array(a) => {
            let items = a.iter().map(|x| toml_to_py(py, x)).collect::<PyResult<Vec<_>>>()?;
            PyList::new(py, items)?.into_any()
        }
        toml::Value::Table(t) => {
            let d = PyDict::new(py);
            for (k, x) in t {
                d.set_item(k, toml_to_py(py, x)?)?;
            }
            d.into_any()
        }
    })
}

/// A Python object as a TOML value; `None` in a dict leaves the field out
/// (its default). `field` names where it sits, for the error.
fn py_to_toml(py: Python<'_>, obj: &Bound<'_, PyAny>, field: &str) -> PyResult<Option<toml::Value>> {
    if obj.is_none() {
        return Ok(None);
    }
    if let Ok(b) = obj.cast::<PyBool>() {
        return Ok(Some(toml::Value::Boolean(b.is_true())));
    }
    if obj.is_instance_of::<PyInt>() {
        return match obj.extract::<i64>() {
            Ok(i) => Ok(Some(toml::Value::Integer(i))),
            Err(_) => Err(field_error(py, field, "integer out of range")),
        };
    }
    if let Ok(s) = obj.cast::<PyString>() {
        return Ok(Some(toml::Value::String(s.extract::<String>()?)));
    }
    if let Ok(d) = obj.cast::<PyDict>() {
        let mut t = toml::Table::new();
        for (k, x) in d.iter() {
            let Ok(key) = k.extract::<String>() else {
                return Err(field_error(py, field, "keys of a table must be strings"));
            };
            let path = if field.is_empty() { key.clone() } else { format!("{field}.{key}") };
            if let Some(v) = py_to_toml(py, &x, &path)? {
                t.insert(key, v);
            }
        }
        return Ok(Some(toml::Value::Table(t)));
    }
    if obj.is_instance_of::<PyList>() || obj.is_instance_of::<PyTuple>() || obj.hasattr("tolist")? {
        // a list, a tuple, or a NumPy array or scalar (by its `tolist`)
        let items = if obj.hasattr("tolist")? { obj.call_method0("tolist")? } else { obj.clone() };
        if !(items.is_instance_of::<PyList>() || items.is_instance_of::<PyTuple>()) {
            return py_to_toml(py, &items, field);
        }
        let mut out = Vec::new();
        for (q, x) in items.try_iter()?.enumerate() {
            match py_to_toml(py, &x?, &format!("{field}[{q}]"))? {
                Some(v) => out.push(v),
                None => return Err(field_error(py, &format!("{field}[{q}]"), "None is not a value")),
            }
        }
        return Ok(Some(toml::Value::Array(out)));
    }
    match obj.extract::<f64>() {
        Ok(f) => Ok(Some(toml::Value::Float(f))),
        Err(_) => Err(field_error(py, field, format!("cannot use a {} here", obj.get_type().name()?))),
    }
}

/// A JSON value as a Python object.
fn json_to_py<'py>(py: Python<'py>, v: &serde_json::Value) -> PyResult<Bound<'py, PyAny>> {
    Ok(match v {
        serde_json::Value::Null => py.None().into_bound(py),
        serde_json::Value::Bool(b) => PyBool::new(py, *b).to_owned().into_any(),
        serde_json::Value::Number(n) => match (n.as_i64(), n.as_u64()) {
            (Some(i), _) => i.into_pyobject(py)?.into_any(),
            (None, Some(u)) => u.into_pyobject(py)?.into_any(),
            _ => PyFloat::new(py, n.as_f64().unwrap_or(f64::NAN)).into_any(),
        },
        serde_json::Value::String(s) => PyString::new(py, s).into_any(),
        serde_json::Value::Array(a) => {
            let items = a.iter().map(|x| json_to_py(py, x)).collect::<PyResult<Vec<_>>>()?;
            PyList::new(py, items)?.into_any()
        }
        serde_json::Value::Object(o) => {
            let d = PyDict::new(py);
            for (k, x) in o {
                d.set_item(k, json_to_py(py, x)?)?;
            }
            d.into_any()
        }
    })
}

/// A Python object as JSON (for `solve`); `field` names where it sits.
fn py_to_json(py: Python<'_>, obj: &Bound<'_, PyAny>, field: &str) -> PyResult<serde_json::Value> {
    if obj.is_none() {
        return Ok(serde_json::Value::Null);
    }
    Ok(match py_to_toml(py, obj, field)? {
        None => serde_json::Value::Null,
        Some(v) => toml_json(v),
    })
}

fn toml_json(v: toml::Value) -> serde_json::Value {
    match v {
        toml::Value::String(s) => serde_json::Value::String(s),
        toml::Value::Integer(i) => serde_json::Value::from(i),
        toml::Value::Float(f) => {
            serde_json::Number::from_f64(f).map_or(serde_json::Value::Null, serde_json::Value::Number)
        }
        toml::Value::Boolean(b) => serde_json::Value::Bool(b),
        toml::Value::Datetime(d) => serde_json::Value::String(d.to_string()),
        toml::Value::Array(a) => serde_json::Value::Array(a.into_iter().map(toml_json).collect()),
        toml::Value::Table(t) => serde_json::Value::Object(t.into_iter().map(|(k, x)| (k, toml_json(x))).collect()),
    }
}

// ---------------------------------------------------------------- scenario

/// A scenario: the TOML file of `swarmtrack run`, read and changed field
/// by field (dotted paths: `s["tracking.horizon"] = 5`). Every change is
/// validated at once; an invalid one raises `ConfigError` and changes
/// nothing.
#[pyclass(module = "swarmtrack._swarmtrack")]
#[derive(Clone)]
struct Scenario {
    inner: RustScenario,
}

impl Scenario {
    fn value(&self) -> PyResult<toml::Value> {
        toml::Value::try_from(&self.inner).map_err(|e| PyRuntimeError::new_err(format!("scenario: {e}")))
    }
}

#[pymethods]
impl Scenario {
    /// A scenario from a TOML file, a TOML text or a dict.
    #[new]
    fn new(py: Python<'_>, source: &Bound<'_, PyAny>) -> PyResult<Self> {
        if let Ok(d) = source.cast::<PyDict>() {
            return Self::from_dict(py, d);
        }
        if let Ok(s) = source.extract::<String>() {
            if s.trim_end().ends_with(".toml") && !s.contains('\n') && !s.contains('=') {
                return Self::from_file(py, source);
            }
            return Self::from_toml(py, &s);
        }
        if source.hasattr("__fspath__")? {
            return Self::from_file(py, source);
        }
        Err(field_error(py, "scenario", "give a path, a TOML text or a dict"))
    }

    /// Reads a TOML file (a recording's path is relative to it).
    #[staticmethod]
    fn from_file(py: Python<'_>, path: &Bound<'_, PyAny>) -> PyResult<Self> {
        let path: std::path::PathBuf = path.extract()?;
        py.detach(|| RustScenario::from_file(&path)).map(|inner| Self { inner }).map_err(|e| config_error(py, e))
    }

    /// Parses a TOML text.
    #[staticmethod]
    fn from_toml(py: Python<'_>, text: &str) -> PyResult<Self> {
        RustScenario::from_toml(text).map(|inner| Self { inner }).map_err(|e| config_error(py, e))
    }

    /// A scenario from a dict shaped like the TOML file (`None` leaves a
    /// field at its default).
    #[staticmethod]
    fn from_dict(py: Python<'_>, d: &Bound<'_, PyDict>) -> PyResult<Self> {
        let value = py_to_toml(py, d.as_any(), "")?.unwrap_or(toml::Value::Table(toml::Table::new()));
        RustScenario::from_toml_value(value).map(|inner| Self { inner }).map_err(|e| config_error(py, e))
    }

    /// A built-in scenario by its file stem (`library()` lists them).
    #[staticmethod]
    fn builtin(py: Python<'_>, name: &str) -> PyResult<Self> {
        library::scenario(name).map(|inner| Self { inner }).map_err(|e| config_error(py, e))
    }

    /// The whole scenario, every field resolved, as a dict.
    fn to_dict<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyAny>> {
        toml_to_py(py, &self.value()?)
    }

    /// The whole scenario as TOML text.
    fn to_toml(&self) -> PyResult<String> {
        toml::to_string(&self.inner).map_err(|e| PyRuntimeError::new_err(format!("scenario: {e}")))
    }

    /// The value of a field by its dotted path.
    fn get<'py>(&self, py: Python<'py>, field: &str) -> PyResult<Bound<'py, PyAny>> {
        let whole = self.value()?;
        let mut at = &whole;
        for part in field.split('.') {
            match at.get(part) {
                Some(x) => at = x,
                None => return Err(field_error(py, field, "no such field (or it is unset)")),
            }
        }
        toml_to_py(py, at)
    }

    /// Sets a field by its dotted path (`None` unsets it, to its default),
    /// validating the whole scenario.
    fn set(&mut self, py: Python<'_>, field: &str, value: &Bound<'_, PyAny>) -> PyResult<()> {
        let mut whole = self.value()?;
        let new = py_to_toml(py, value, field)?;
        let parts: Vec<&str> = field.split('.').collect();
        let Some((last, path)) = parts.split_last() else {
            return Err(field_error(py, field, "empty field"));
        };
        let mut at = &mut whole;
        for part in path {
            let toml::Value::Table(t) = at else {
                return Err(field_error(py, field, format!("`{part}` is not a table")));
            };
            at = t.entry(part.to_string()).or_insert_with(|| toml::Value::Table(toml::Table::new()));
        }
        let toml::Value::Table(t) = at else {
            return Err(field_error(py, field, "the field's parent is not a table"));
        };
        match new {
            Some(v) => {
                t.insert(last.to_string(), v);
            }
            None => {
                t.remove(*last);
            }
        }
        self.inner = RustScenario::from_toml_value(whole).map_err(|e| config_error(py, e))?;
        Ok(())
    }

    fn __getitem__<'py>(&self, py: Python<'py>, field: &str) -> PyResult<Bound<'py, PyAny>> {
        self.get(py, field)
    }

    fn __setitem__(&mut self, py: Python<'_>, field: &str, value: &Bound<'_, PyAny>) -> PyResult<()> {
        self.set(py, field, value)
    }

    /// The scenario's name.
    #[getter]
    fn name(&self) -> String {
        self.inner.name.clone()
    }

    /// Agents in the team.
    #[getter]
    fn agents(&self) -> usize {
        self.inner.agents.count()
    }

    /// Targets.
    #[getter]
    fn targets(&self) -> usize {
        self.inner.targets.count()
    }

    /// Steps of a run.
    #[getter]
    fn steps(&self) -> usize {
        self.inner.steps
    }

    /// The seed of every random draw.
    #[getter]
    fn seed(&self) -> u64 {
        self.inner.seed
    }

    fn __repr__(&self) -> String {
        format!(
            "Scenario(name={:?}, agents={}, targets={}, steps={}, seed={})",
            self.inner.name,
            self.inner.agents.count(),
            self.inner.targets.count(),
            self.inner.steps,
            self.inner.seed
        )
    }

    fn __eq__(&self, other: &Self) -> bool {
        self.inner == other.inner
    }
}

/// The built-in scenarios' names.
#[pyfunction]
fn library_names() -> Vec<&'static str> {
    library::FILES.iter().map(|(name, _)| *name).collect()
}

// ---------------------------------------------------------------- records

fn f64_matrix<'py>(py: Python<'py>, flat: Vec<f64>, cols: usize) -> PyResult<Bound<'py, PyAny>> {
    let rows = flat.len().checked_div(cols).unwrap_or(0);
    Ok(PyArray1::from_vec(py, flat).reshape([rows, cols])?.into_any())
}

/// A step record as a dict: every field of the trace's line, with the
/// per-agent and per-target vectors as arrays.
fn record_to_py<'py>(py: Python<'py>, r: &StepRecord) -> PyResult<Bound<'py, PyDict>> {
    let json = serde_json::to_value(r).map_err(|e| PyRuntimeError::new_err(format!("record: {e}")))?;
    let d = json_to_py(py, &json)?.cast_into::<PyDict>()?;
    d.set_item("agents", f64_matrix(py, r.agents.iter().flatten().copied().collect(), 3)?)?;
    d.set_item("targets", f64_matrix(py, r.targets.iter().flatten().copied().collect(), 2)?)?;
    d.set_item("centroids", f64_matrix(py, r.centroids.iter().flatten().copied().collect(), 2)?)?;
    if r.target_ids.is_empty() {
        // synthetic targets: a target's id is its index
        let ids: Vec<i64> = (0..r.targets.len() as i64).collect();
        d.set_item("target_ids", ids.into_pyarray(py))?;
    }
    let owners: Vec<i64> = r.assignment.iter().map(|o| o.map_or(-1, |i| i as i64)).collect();
    d.set_item("assignment", owners.into_pyarray(py))?;
    let regions = PyList::empty(py);
    for region in &r.regions {
        let rings = PyList::empty(py);
        for ring in region {
            rings.append(f64_matrix(py, ring.iter().flatten().copied().collect(), 2)?)?;
        }
        regions.append(rings)?;
    }
    d.set_item("regions", regions)?;
    Ok(d)
}

// ---------------------------------------------------------------- simulation

/// A closed-loop simulation of a scenario (`Simulation(scenario)`).
#[pyclass(module = "swarmtrack._swarmtrack")]
struct Simulation {
    inner: Mutex<RustSimulation>,
}

#[pymethods]
impl Simulation {
    #[new]
    fn new(py: Python<'_>, scenario: &Scenario) -> PyResult<Self> {
        let s = scenario.inner.clone();
        py.detach(|| RustSimulation::new(&s))
            .map(|inner| Self { inner: Mutex::new(inner) })
            .map_err(|e| config_error(py, e))
    }

    /// Runs one step and returns its record (a dict; module docs).
    fn step<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyDict>> {
        // the lock is taken with the GIL released, so that a thread waiting
        // for it never holds the GIL this one needs back
        let r = py.detach(|| {
            let mut sim = locked(&self.inner);
            (!sim.finished()).then(|| sim.step())
        });
        let Some(r) = r else {
            return Err(field_error(py, "steps", "the run has reached its last step"));
        };
        record_to_py(py, &r)
    }

    /// Runs the remaining steps; returns the summary (the run's
    /// `summary.json` as a dict), and with `records=True` the pair
    /// `(summary, records)`.
    #[pyo3(signature = (records = false))]
    fn run<'py>(&self, py: Python<'py>, records: bool) -> PyResult<Bound<'py, PyAny>> {
        let (summary, collected) = py.detach(|| {
            let mut guard = locked(&self.inner);
            let sim = &mut *guard;
            let mut c = RecordCollector::default();
            let summary =
                if records { swarmtrack_sim::run(sim, &mut [&mut c]) } else { swarmtrack_sim::run(sim, &mut []) };
            (summary, c.records)
        });
        let json = serde_json::to_value(&summary).map_err(|e| PyRuntimeError::new_err(format!("summary: {e}")))?;
        let summary = json_to_py(py, &json)?;
        if !records {
            return Ok(summary);
        }
        let list = PyList::empty(py);
        for r in &collected {
            list.append(record_to_py(py, r)?)?;
        }
        Ok(PyTuple::new(py, [summary, list.into_any()])?.into_any())
    }

    /// The next step's index.
    #[getter]
    fn k(&self) -> usize {
        locked(&self.inner).k
    }

    /// Whether every step has run.
    #[getter]
    fn finished(&self) -> bool {
        locked(&self.inner).finished()
    }

    /// Agent positions now, `(n, 3)`.
    #[getter]
    fn positions<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyAny>> {
        let sim = locked(&self.inner);
        let flat = sim.agents.iter().flat_map(|a| {
            let p = a.state.position();
            [p.x, p.y, p.z]
        });
        f64_matrix(py, flat.collect(), 3)
    }

    /// True target positions now, `(m, 2)` (absent recorded targets too).
    #[getter]
    fn target_positions<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyAny>> {
        f64_matrix(py, locked(&self.inner).targets.positions.iter().flat_map(|t| [t.x, t.y]).collect(), 2)
    }

    /// The scenario being run.
    #[getter]
    fn scenario(&self) -> Scenario {
        Scenario { inner: locked(&self.inner).scenario.clone() }
    }
}

// ---------------------------------------------------------------- solve

/// Solves one local tracking problem: the request and response of
/// `swarmtrack solve` (a dict or a JSON text in; a dict out).
#[pyfunction]
fn solve<'py>(py: Python<'py>, request: &Bound<'py, PyAny>) -> PyResult<Bound<'py, PyAny>> {
    let text = match request.extract::<String>() {
        Ok(s) => s,
        Err(_) => py_to_json(py, request, "problem")?.to_string(),
    };
    let req = swarmtrack_track::request::parse_request(&text).map_err(|e| config_error(py, e))?;
    let solved = py.detach(|| req.solve());
    match solved {
        Ok((_, response)) => {
            let json =
                serde_json::to_value(&response).map_err(|e| PyRuntimeError::new_err(format!("response: {e}")))?;
            json_to_py(py, &json)
        }
        Err(swarmtrack_track::TrackError::Invalid(e)) => Err(config_error(py, e)),
        Err(e) => Err(PyRuntimeError::new_err(e.to_string())),
    }
}

// ---------------------------------------------------------------- environment

/// The core of the environments: the closed loop where each agent's
/// control input is an action (swarmtrack.env builds PettingZoo and
/// Gymnasium on it). Observations and actions are flat, agent-major.
#[pyclass(module = "swarmtrack._swarmtrack")]
struct EnvCore {
    inner: Mutex<RustEnvironment>,
}

#[pymethods]
impl EnvCore {
    #[new]
    #[pyo3(signature = (scenario, seed = None, horizon = None, max_targets = None, uncovered_penalty = 1000.0, baseline = true))]
    fn new(
        py: Python<'_>,
        scenario: &Scenario,
        seed: Option<u64>,
        horizon: Option<usize>,
        max_targets: Option<usize>,
        uncovered_penalty: f64,
        baseline: bool,
    ) -> PyResult<Self> {
        let mut s = scenario.inner.clone();
        if let Some(seed) = seed {
            s.seed = seed;
        }
        let options = EnvOptions { horizon, max_targets, uncovered_penalty, baseline };
        py.detach(|| RustEnvironment::new(&s, options))
            .map(|inner| Self { inner: Mutex::new(inner) })
            .map_err(|e| config_error(py, e))
    }

    /// A new episode (on `seed` when given).
    #[pyo3(signature = (seed = None))]
    fn reset(&self, py: Python<'_>, seed: Option<u64>) -> PyResult<()> {
        py.detach(|| locked(&self.inner).reset(seed)).map_err(|e| config_error(py, e))
    }

    /// `(state (n, 6), centroid (n, 2), targets (n, K, 2), mask (n, K)
    /// int8, active (n,) int8)` of the current step.
    fn observe<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyTuple>> {
        let env = locked(&self.inner);
        let o = env.observations();
        let n = env.agents();
        let k = env.max_targets();
        let state = PyArray1::from_slice(py, &o.state).reshape([n, swarmtrack_sim::environment::STATE_DIM])?;
        let centroid = PyArray1::from_slice(py, &o.centroid).reshape([n, 2])?;
        let targets = PyArray1::from_slice(py, &o.targets).reshape([n, k, 2])?;
        let mask: Vec<i8> = o.mask.iter().map(|&m| m as i8).collect();
        let mask = PyArray1::from_vec(py, mask).reshape([n, k])?;
        let active: Vec<i8> = o.active.iter().map(|&m| m as i8).collect();
        PyTuple::new(
            py,
            [
                state.into_any(),
                centroid.into_any(),
                targets.into_any(),
                mask.into_any(),
                PyArray1::from_vec(py, active).into_any(),
            ],
        )
    }

    /// The thesis's two-layer controller's inputs for this step, flat.
    fn baseline_actions<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyArray1<f64>>> {
        locked(&self.inner).baseline_actions().map(|a| a.into_pyarray(py)).map_err(|e| config_error(py, e))
    }

    /// Acts with every agent's input (flat float64, agent order); returns
    /// `(rewards (n,), shares (n,), uncovered (n,), cost, done)` where
    /// `cost` is J (2.7) of the step (the record's `cost_single_step`).
    #[allow(clippy::type_complexity)]
    fn step<'py>(
        &self,
        py: Python<'py>,
        actions: PyReadonlyArray1<'py, f64>,
    ) -> PyResult<(Bound<'py, PyArray1<f64>>, Bound<'py, PyArray1<f64>>, Bound<'py, PyArray1<i64>>, f64, bool)> {
        let a: Vec<f64> = match actions.as_slice() {
            Ok(s) => s.to_vec(),
            Err(_) => actions.as_array().iter().copied().collect(),
        };
        let t = py.detach(|| locked(&self.inner).step(&a)).map_err(|e| config_error(py, e))?;
        let uncovered: Vec<i64> = t.uncovered.iter().map(|&u| u as i64).collect();
        Ok((
            t.rewards.into_pyarray(py),
            t.shares.into_pyarray(py),
            uncovered.into_pyarray(py),
            t.record.cost_single_step,
            t.done,
        ))
    }

    /// Per agent, the numbers of its action.
    #[getter]
    fn action_dims(&self) -> Vec<usize> {
        locked(&self.inner).action_dims()
    }

    /// Per agent, the bound on each component of its action.
    #[getter]
    fn action_bounds(&self) -> Vec<f64> {
        locked(&self.inner).action_bounds()
    }

    /// Number of agents.
    #[getter]
    fn agents(&self) -> usize {
        locked(&self.inner).agents()
    }

    /// Rows of sensed targets in an observation.
    #[getter]
    fn max_targets(&self) -> usize {
        locked(&self.inner).max_targets()
    }

    /// The step the next action acts at.
    #[getter]
    fn k(&self) -> usize {
        locked(&self.inner).step_index()
    }

    /// Whether the episode has reached its horizon.
    #[getter]
    fn done(&self) -> bool {
        locked(&self.inner).done()
    }

    /// Steps in an episode.
    #[getter]
    fn horizon(&self) -> usize {
        locked(&self.inner).scenario().steps
    }

    /// The area `(e_min, e_max, n_min, n_max)`.
    #[getter]
    fn area(&self) -> (f64, f64, f64, f64) {
        let env = locked(&self.inner);
        let a = &env.scenario().area;
        (a.e_min, a.e_max, a.n_min, a.n_max)
    }
}

/// The extension module.
#[pymodule]
fn _swarmtrack(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add("ConfigError", m.py().get_type::<ConfigError>())?;
    m.add("__version__", env!("CARGO_PKG_VERSION"))?;
    m.add_class::<Scenario>()?;
    m.add_class::<Simulation>()?;
    m.add_class::<EnvCore>()?;
    m.add_function(wrap_pyfunction!(solve, m)?)?;
    m.add_function(wrap_pyfunction!(library_names, m)?)?;
    Ok(())
}
