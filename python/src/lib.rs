//! `gaincert._gaincert`: the Python extension module, a thin layer over the gaincert library.
//!
//! Every computation is the library's; this module converts arguments (numpy arrays, dicts)
//! and results (JSON documents, numpy arrays), releases the GIL around the library's work, and
//! maps its errors: bad input to `gaincert.InputError` (with `file`, `field`, `line`,
//! `column`), anything else to `gaincert.GaincertError`. The Python package (`gaincert/`)
//! wraps these in typed classes.

use gaincert::analysis::SensitivityProblem;
use gaincert::analysis::metrics::metrics_at;
use gaincert::cli::{self, Outcome};
use gaincert::input::{Folder, InputError as LibInputError, InputLog};
use gaincert::kinematics::{Jacobian, TaskSpace, jacobian};
use gaincert::model::Chain;
use gaincert::optimize::pipeline::PipelineError;
use gaincert::sim::Start;
use gaincert::study::dto::RobotRefDto;
use gaincert::study::{LoadOptions, Override, Study as LibStudy, load_robot};
use gaincert::validation::certificate::certify_scenario;
use gaincert::validation::closed_loop::{sim_setup, sweep_h0};
use gaincert::validation::run_files::run_summary_json;
use gaincert::validation::sampled::Criterion;
use numpy::ndarray::{Array2, Array3};
use numpy::{IntoPyArray, PyArray1, PyArrayMethods, PyReadonlyArrayDyn, PyUntypedArrayMethods};
use pyo3::create_exception;
use pyo3::exceptions::{PyRuntimeError, PyValueError};
use pyo3::prelude::*;
use pyo3::types::PyDict;
use std::borrow::Cow;
use std::path::{Path, PathBuf};

create_exception!(
    _gaincert,
    InputError,
    PyValueError,
    "Bad input: a file, field or argument gaincert refuses. Attributes: `file` (the file, or the \
     argument such as `kp` or `--margin`), `field` (dotted path, or None), `line` and `column` \
     (1-based, or None), `message`, `context` (what was being done, or None)."
);
create_exception!(
    _gaincert,
    GaincertError,
    PyRuntimeError,
    "A failure that is not bad input (an output that cannot be written, a solver error)."
);

/// The Python exception for a library input error, its parts as attributes.
fn input_error(py: Python<'_>, e: &LibInputError) -> PyErr {
    let err = InputError::new_err(e.to_string());
    let value = err.value(py);
    let (line, column) = match e.line_col {
        Some((l, c)) => (Some(l), Some(c)),
        None => (None, None),
    };
    // Setting attributes on a fresh exception instance cannot fail but for memory exhaustion,
    // which then surfaces as that error instead of this one.
    let set = || -> PyResult<()> {
        value.setattr("file", e.file.display().to_string())?;
        value.setattr("field", e.field.clone())?;
        value.setattr("line", line)?;
        value.setattr("column", column)?;
        value.setattr("message", e.message.clone())?;
        value.setattr("context", None::<String>)?;
        Ok(())
    };
    match set() {
        Ok(()) => err,
        Err(other) => other,
    }
}

/// Bad input from anyhow's chain (the CLI layer's errors: an input error, or an optimisation
/// request the optimiser refuses as bad input) or any other failure.
fn any_error(py: Python<'_>, e: &anyhow::Error) -> PyErr {
    let input = e
        .chain()
        .find_map(|c| c.downcast_ref::<LibInputError>())
        .cloned()
        .or_else(|| {
            e.chain()
                .find_map(|c| c.downcast_ref::<PipelineError>())
                .filter(|p| p.is_input_error())
                .map(|p| LibInputError::new("optimize", None, p.to_string()))
        });
    match input {
        Some(ie) => {
            let err = input_error(py, &ie);
            // What was being done (the CLI prints it before the message) is kept as `context`.
            if e.downcast_ref::<LibInputError>().is_none() {
                let _ = err.value(py).setattr("context", e.to_string());
            }
            err
        }
        None => GaincertError::new_err(format!("{e:#}")),
    }
}

/// Bad input about a call's argument (`what`, `field`).
fn argument_error(py: Python<'_>, what: &str, field: Option<&str>, message: impl Into<String>) -> PyErr {
    input_error(py, &LibInputError::new(what, field, message))
}

/// A value of a study override: a string as given, anything else as its JSON text.
fn override_value(v: &Bound<'_, PyAny>) -> PyResult<String> {
    if let Ok(s) = v.extract::<String>() {
        return Ok(s);
    }
    let json = v.py().import("json")?;
    json.call_method1("dumps", (v,))?.extract()
}

/// A study: loaded, validated and ready to certify, simulate, check, optimise or audit.
#[pyclass(module = "gaincert._gaincert", frozen)]
struct Study {
    inner: LibStudy,
    path: PathBuf,
    /// The `--set` words, for the commands run through the command line's code path.
    set: Vec<String>,
    allow_outside_paths: bool,
}

#[pymethods]
impl Study {
    /// Loads a study file; `set` maps dotted keys to values (the CLI's `--set KEY=VALUE`).
    #[staticmethod]
    #[pyo3(signature = (path, set = None, allow_outside_paths = false))]
    fn load(
        py: Python<'_>,
        path: PathBuf,
        set: Option<&Bound<'_, PyDict>>,
        allow_outside_paths: bool,
    ) -> PyResult<Self> {
        let mut words = Vec::new();
        if let Some(d) = set {
            for (k, v) in d.iter() {
                words.push(format!("{}={}", k.extract::<String>()?, override_value(&v)?));
            }
        }
        let overrides = words
            .iter()
            .map(|s| Override::parse(s))
            .collect::<Result<Vec<_>, _>>()
            .map_err(|e| input_error(py, &e))?;
        let options = LoadOptions {
            allow_outside_paths,
            overrides,
        };
        let inner = py
            .detach(|| LibStudy::load_with(&path, &options))
            .map_err(|e| input_error(py, &e))?;
        Ok(Self {
            inner,
            path,
            set: words,
            allow_outside_paths,
        })
    }

    /// The study's name.
    #[getter]
    fn name(&self) -> String {
        self.inner.name.clone()
    }

    /// The study file.
    #[getter]
    fn path(&self) -> PathBuf {
        self.path.clone()
    }

    /// The robot of the study.
    #[getter]
    fn robot(&self) -> Robot {
        Robot {
            chain: self.inner.chain.clone(),
        }
    }

    /// The study's task space: `planar_xy`, `translation` or `full`.
    #[getter]
    fn task(&self) -> &'static str {
        self.inner.task.name()
    }

    /// The characteristic length of a `full` task space (m), else None.
    #[getter]
    fn characteristic_length_m(&self) -> Option<f64> {
        match self.inner.task {
            TaskSpace::Full {
                characteristic_length_m,
            } => Some(characteristic_length_m),
            _ => None,
        }
    }

    /// The study's Kp (N·m/rad, chain order).
    #[getter]
    fn kp<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray1<f64>> {
        self.inner.gains.kp_nm_per_rad.clone().into_pyarray(py)
    }

    /// The command-line words that load this study as it was loaded (`--set`, and
    /// `--allow-outside-paths`), for the commands.
    #[getter]
    fn load_words(&self) -> Vec<String> {
        let mut w: Vec<String> = self.set.iter().flat_map(|s| ["--set".to_owned(), s.clone()]).collect();
        if self.allow_outside_paths {
            w.push("--allow-outside-paths".to_owned());
        }
        w
    }

    /// `certify`: the certificate JSON (as `certificate.json`) and whether the command would
    /// pass (exit 0).
    #[pyo3(signature = (h0 = None, criterion = None, validate = false))]
    fn certify_json(
        &self,
        py: Python<'_>,
        h0: Option<Vec<f64>>,
        criterion: Option<&str>,
        validate: bool,
    ) -> PyResult<(String, bool)> {
        let criterion = criterion.map(|c| parse_criterion(py, c)).transpose()?;
        let h0 = h0.unwrap_or_default();
        let done = py
            .detach(|| cli::certify::certified(&self.inner, &h0, criterion, validate))
            .map_err(|e| any_error(py, &e))?;
        let json = serde_json::to_string(&done.certificate).map_err(|e| GaincertError::new_err(e.to_string()))?;
        Ok((json, done.outcome() == Outcome::Pass))
    }

    /// `simulate` at one H0: the summary JSON (as `summary.json`) and the recorded time series
    /// as numpy arrays.
    #[pyo3(signature = (h0, start = "impact"))]
    fn simulate_raw<'py>(&self, py: Python<'py>, h0: f64, start: &str) -> PyResult<(String, Bound<'py, PyDict>)> {
        gaincert::input::checks::h0_m_per_n("h0", h0).map_err(|e| argument_error(py, "h0", None, e.message))?;
        let scenario = self.inner.scenario();
        let setup = sim_setup(&scenario).map_err(|e| input_error(py, &e))?;
        let start = match start {
            "impact" => Start::Impact,
            "sliding" => Start::sliding_after_impact(&setup),
            other => {
                return Err(argument_error(
                    py,
                    "start",
                    None,
                    format!("expected `impact` or `sliding`, got `{other}`"),
                ));
            }
        };
        let out = py.detach(|| {
            let (_, cert) = certify_scenario(&scenario);
            sweep_h0(&scenario, &cert, &[h0], false, start)
        });
        let (sweep, runs) = out.map_err(|e| input_error(py, &e))?;
        let summary = run_summary_json(&self.inner, &sweep.runs[0], &runs[0]);
        let ts = runs[0].recorded();
        let n = ts.dof;
        let rows = ts.t_s.len();
        let d = PyDict::new(py);
        let matrix = |v: &[f64], w: usize| Array2::from_shape_vec((rows, w), v.to_vec());
        let shape_err = |e: numpy::ndarray::ShapeError| GaincertError::new_err(e.to_string());
        d.set_item("t_s", ts.t_s.clone().into_pyarray(py))?;
        d.set_item("q", matrix(&ts.q, n).map_err(shape_err)?.into_pyarray(py))?;
        d.set_item("qd", matrix(&ts.qd, n).map_err(shape_err)?.into_pyarray(py))?;
        d.set_item(
            "q_desired",
            matrix(&ts.q_desired, n).map_err(shape_err)?.into_pyarray(py),
        )?;
        d.set_item(
            "tip_world_m",
            matrix(&ts.tip_world_m, 3).map_err(shape_err)?.into_pyarray(py),
        )?;
        d.set_item("normal_force_n", ts.normal_force_n.clone().into_pyarray(py))?;
        d.set_item("tangential_force_n", ts.tangential_force_n.clone().into_pyarray(py))?;
        d.set_item("normal_force_max_n", ts.normal_force_max_n.clone().into_pyarray(py))?;
        d.set_item("contact_losses", ts.contact_losses.clone().into_pyarray(py))?;
        d.set_item(
            "delta_x_task_m",
            matrix(&ts.delta_x_task_m, ts.task_dim)
                .map_err(shape_err)?
                .into_pyarray(py),
        )?;
        d.set_item("tau", matrix(&ts.tau, n).map_err(shape_err)?.into_pyarray(py))?;
        d.set_item(
            "commanded_penetration_m",
            ts.commanded_penetration_m.clone().into_pyarray(py),
        )?;
        Ok((summary.to_string(), d))
    }
}

/// `sampled`, `eq19` or `both`.
fn parse_criterion(py: Python<'_>, s: &str) -> PyResult<Criterion> {
    <Criterion as clap::ValueEnum>::from_str(s, false).map_err(|_| {
        argument_error(
            py,
            "criterion",
            None,
            format!("expected `sampled`, `eq19` or `both`, got `{s}`"),
        )
    })
}

/// A serial chain: a robot JSON or a URDF chain from base to tip.
#[pyclass(module = "gaincert._gaincert", frozen)]
struct Robot {
    chain: Chain,
}

#[pymethods]
impl Robot {
    /// The chain from `base` to `tip` of a URDF file; `tip_offset` is the tip point in the tip
    /// link's frame (m).
    #[staticmethod]
    #[pyo3(signature = (path, base, tip, tip_offset = None))]
    fn from_urdf(
        py: Python<'_>,
        path: PathBuf,
        base: String,
        tip: String,
        tip_offset: Option<[f64; 3]>,
    ) -> PyResult<Self> {
        load(py, &path, Some(base), Some(tip), tip_offset)
    }

    /// A gaincert robot JSON file.
    #[staticmethod]
    fn from_json(py: Python<'_>, path: PathBuf) -> PyResult<Self> {
        load(py, &path, None, None, None)
    }

    /// The chain's name.
    #[getter]
    fn name(&self) -> String {
        self.chain.name.clone()
    }

    /// Joints n.
    #[getter]
    fn dof(&self) -> usize {
        self.chain.dof()
    }

    /// Joint names, chain order.
    #[getter]
    fn joint_names(&self) -> Vec<String> {
        self.chain.joint_names().into_iter().map(str::to_owned).collect()
    }

    /// Joint limits (rad or m), shape (n, 2): lower, upper.
    #[getter]
    fn joint_limits<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, numpy::PyArray2<f64>>> {
        let b = gaincert::analysis::scan::JointBox::from_limits(&self.chain);
        let v: Vec<f64> = b.lower.iter().zip(&b.upper).flat_map(|(l, u)| [*l, *u]).collect();
        Ok(Array2::from_shape_vec((self.chain.dof(), 2), v)
            .map_err(|e| GaincertError::new_err(e.to_string()))?
            .into_pyarray(py))
    }

    /// World tip position (m): shape (3,) for q of shape (n,), (N, 3) for (N, n).
    fn fk<'py>(&self, py: Python<'py>, q: PyReadonlyArrayDyn<'py, f64>) -> PyResult<Bound<'py, PyAny>> {
        let c = configurations(py, &self.chain, &q)?;
        let out = py.detach(|| {
            each_jacobian(&self.chain, &c.flat, c.rows, 3, |j, out| {
                out.copy_from_slice(j.world_tip_m.as_slice())
            })
        });
        shaped(py, out, c.rows, c.batch, &[3])
    }

    /// The task Jacobian (m/rad): shape (m, n) for q of shape (n,), (N, m, n) for (N, n).
    /// `task`: `planar_xy` (m = 2), `translation` (3) or `full` (6, rotational rows times
    /// `characteristic_length_m`).
    #[pyo3(signature = (q, task = "translation", characteristic_length_m = None))]
    fn jacobian<'py>(
        &self,
        py: Python<'py>,
        q: PyReadonlyArrayDyn<'py, f64>,
        task: &str,
        characteristic_length_m: Option<f64>,
    ) -> PyResult<Bound<'py, PyAny>> {
        let task = task_space(py, task, characteristic_length_m)?;
        let c = configurations(py, &self.chain, &q)?;
        let n = self.chain.dof();
        let m = task.dim();
        let out = py.detach(|| {
            each_jacobian(&self.chain, &c.flat, c.rows, m * n, |j, block| {
                gaincert::with_task_dim!(task, M => {
                    for i in 0..n {
                        let col = task.column::<M>(&j.lin[i], &j.ang[i]);
                        for r in 0..M {
                            block[r * n + i] = col[r];
                        }
                    }
                })
            })
        });
        shaped(py, out, c.rows, c.batch, &[m, n])
    }
}

/// Loads a robot file as `scan --robot` does.
fn load(
    py: Python<'_>,
    path: &Path,
    base: Option<String>,
    tip: Option<String>,
    tip_offset: Option<[f64; 3]>,
) -> PyResult<Robot> {
    let r = RobotRefDto {
        file: path.display().to_string(),
        base_link: base,
        tip_link: tip,
        tip_offset_m: tip_offset,
    };
    let chain = load_robot(
        Path::new("robot"),
        &Folder::working_directory(),
        &r,
        &mut InputLog::default(),
    )
    .map_err(|e| input_error(py, &e))?;
    Ok(Robot { chain })
}

/// The task space named `task`.
fn task_space(py: Python<'_>, task: &str, characteristic_length_m: Option<f64>) -> PyResult<TaskSpace> {
    match (task, characteristic_length_m) {
        ("planar_xy", None) => Ok(TaskSpace::PlanarXy),
        ("translation", None) => Ok(TaskSpace::Translation),
        ("full", Some(l)) if l.is_finite() && l > 0.0 => Ok(TaskSpace::Full {
            characteristic_length_m: l,
        }),
        ("full", Some(l)) => Err(argument_error(
            py,
            "characteristic_length_m",
            None,
            format!("expected a finite length > 0 in m, got {l}"),
        )),
        ("full", None) => Err(argument_error(
            py,
            "characteristic_length_m",
            None,
            "required with task=\"full\"",
        )),
        ("planar_xy" | "translation", Some(_)) => Err(argument_error(
            py,
            "characteristic_length_m",
            None,
            "only for task=\"full\"",
        )),
        (other, _) => Err(argument_error(
            py,
            "task",
            None,
            format!("expected `planar_xy`, `translation` or `full`, got `{other}`"),
        )),
    }
}

/// Configurations checked: q of shape (n,) or (N, n), n the chain's joints, every value finite.
struct Configurations<'a> {
    /// Row-major joint values, `rows` × n.
    flat: Cow<'a, [f64]>,
    rows: usize,
    /// Whether q was a batch (N, n) rather than one configuration (n,).
    batch: bool,
}

fn configurations<'a>(
    py: Python<'_>,
    chain: &Chain,
    q: &'a PyReadonlyArrayDyn<'_, f64>,
) -> PyResult<Configurations<'a>> {
    let n = chain.dof();
    let shape = q.shape();
    let (rows, batch) = match shape {
        [k] if *k == n => (1, false),
        [r, k] if *k == n => (*r, true),
        _ => {
            return Err(argument_error(
                py,
                "q",
                None,
                format!(
                    "expected shape ({n},) or (N, {n}) for the {n} joints of `{}`, got {shape:?}",
                    chain.name
                ),
            ));
        }
    };
    let flat = row_major(q);
    if let Some(at) = flat.iter().position(|v| !v.is_finite()) {
        let field = if batch {
            format!("q[{}, {}]", at / n, at % n)
        } else {
            format!("q[{at}]")
        };
        return Err(argument_error(
            py,
            "q",
            Some(&field),
            format!("expected a finite joint value, got {}", flat[at]),
        ));
    }
    Ok(Configurations { flat, rows, batch })
}

/// q as one row-major slice: borrowed when the array is C-contiguous, else copied in logical
/// order (`as_slice` also accepts a Fortran-ordered array, whose memory is column-major).
fn row_major<'a>(q: &'a PyReadonlyArrayDyn<'_, f64>) -> Cow<'a, [f64]> {
    match q.as_slice() {
        Ok(s) if q.is_c_contiguous() => Cow::Borrowed(s),
        _ => Cow::Owned(q.as_array().iter().copied().collect()),
    }
}

/// `keep(jacobian, block)` for each of the `rows` configurations of `q` (row-major, `dof`
/// values each), in parallel, into consecutive blocks of `width` values.
fn each_jacobian(
    chain: &Chain,
    q: &[f64],
    rows: usize,
    width: usize,
    keep: impl Fn(&Jacobian, &mut [f64]) + Sync,
) -> Vec<f64> {
    use rayon::prelude::*;
    let n = chain.dof();
    let mut out = vec![0.0; rows * width];
    out.par_chunks_mut(width.max(1))
        .zip(q.par_chunks(n.max(1)))
        .for_each_init(Jacobian::default, |jac, (block, q)| {
            jacobian(chain, q, jac);
            keep(jac, block);
        });
    out
}

/// `out` as an array of shape `inner` (one configuration) or (rows, *inner).
fn shaped<'py>(
    py: Python<'py>,
    out: Vec<f64>,
    rows: usize,
    batch: bool,
    inner: &[usize],
) -> PyResult<Bound<'py, PyAny>> {
    let err = |e: numpy::ndarray::ShapeError| GaincertError::new_err(e.to_string());
    Ok(match (batch, inner) {
        (false, [a]) => PyArray1::from_vec(py, out).reshape([*a])?.into_any(),
        (false, [a, b]) => Array2::from_shape_vec((*a, *b), out)
            .map_err(err)?
            .into_pyarray(py)
            .into_any(),
        (true, [a]) => Array2::from_shape_vec((rows, *a), out)
            .map_err(err)?
            .into_pyarray(py)
            .into_any(),
        (true, [a, b]) => Array3::from_shape_vec((rows, *a, *b), out)
            .map_err(err)?
            .into_pyarray(py)
            .into_any(),
        _ => return Err(GaincertError::new_err("unsupported output shape")),
    })
}

/// σmin(S), σmax(S) (m/N) of S = J Kp⁻¹ Jᵀ (eq. 14 of Part II), σmin(J) (m/rad) and the
/// manipulability √det(J Jᵀ) at each configuration of q (shape (N, n) or (n,)), batched in
/// Rust in parallel with the GIL released: a dict of four arrays of shape (N,) (or floats for
/// one configuration).
#[pyfunction]
#[pyo3(signature = (robot, kp, q, task = "translation", characteristic_length_m = None))]
fn sensitivity<'py>(
    py: Python<'py>,
    robot: &Robot,
    kp: Vec<f64>,
    q: PyReadonlyArrayDyn<'py, f64>,
    task: &str,
    characteristic_length_m: Option<f64>,
) -> PyResult<Bound<'py, PyDict>> {
    let chain = &robot.chain;
    let n = chain.dof();
    if kp.len() != n {
        return Err(argument_error(
            py,
            "kp",
            None,
            format!(
                "expected {n} gains (N·m/rad, chain order: {}), got {}",
                chain.joint_names().join(", "),
                kp.len()
            ),
        ));
    }
    if let Some((i, v)) = kp.iter().enumerate().find(|(_, v)| !(v.is_finite() && **v > 0.0)) {
        return Err(argument_error(
            py,
            "kp",
            Some(&format!("kp[{i}] ({})", chain.joints[i].name)),
            format!("expected a finite gain > 0 in N·m/rad, got {v}"),
        ));
    }
    let task = task_space(py, task, characteristic_length_m)?;
    let c = configurations(py, chain, &q)?;
    let prob = SensitivityProblem {
        task,
        compliance: kp.iter().map(|k| 1.0 / k).collect(),
        directions: Vec::new(),
    };
    let metrics = py.detach(|| {
        metrics_at(chain, &prob, c.rows, |k, qk| {
            qk.copy_from_slice(&c.flat[k * n..(k + 1) * n])
        })
    });
    let d = PyDict::new(py);
    let columns: [(&str, Vec<f64>); 4] = [
        ("sigma_min_s", metrics.iter().map(|m| m.sigma_min_s).collect()),
        ("sigma_max_s", metrics.iter().map(|m| m.sigma_max_s).collect()),
        ("sigma_min_j", metrics.iter().map(|m| m.sigma_min_j).collect()),
        ("manipulability", metrics.iter().map(|m| m.manipulability).collect()),
    ];
    for (name, v) in columns {
        if c.batch {
            d.set_item(name, v.into_pyarray(py))?;
        } else {
            d.set_item(name, v[0])?;
        }
    }
    Ok(d)
}

/// Runs `check`, `optimize` or `audit` from its command-line words (after `gaincert`) through
/// the command line's own code path, files written as the command writes them: the JSON
/// document its `--json` prints and whether it passed (exit 0).
#[pyfunction]
fn run_command(py: Python<'_>, words: Vec<String>) -> PyResult<(String, bool)> {
    let (doc, outcome) = py.detach(|| cli::document(words)).map_err(|e| any_error(py, &e))?;
    Ok((doc.to_string(), outcome == Outcome::Pass))
}

/// The extension module.
#[pymodule]
fn _gaincert(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add("InputError", m.py().get_type::<InputError>())?;
    m.add("GaincertError", m.py().get_type::<GaincertError>())?;
    m.add("__version__", env!("CARGO_PKG_VERSION"))?;
    m.add_class::<Study>()?;
    m.add_class::<Robot>()?;
    m.add_function(wrap_pyfunction!(sensitivity, m)?)?;
    m.add_function(wrap_pyfunction!(run_command, m)?)?;
    Ok(())
}
