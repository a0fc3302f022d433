//! # rac-python
//!
//! The `rac` Python module (built with maturin, `crates/python/pyproject.toml`): a URDF model
//! with its dynamics workspace (`rac.Model`: FK, frame Jacobians, RNEA, CRBA, Coriolis, gravity,
//! ABA, M⁻¹, the task-space bundle, the regressor; NumPy arrays in and out) and the experiment
//! library's runs (`rac.run(spec)`: the summary and the time series of one closed-loop run of
//! the paper cycle, the GIL released while it runs). The pure-Python part of the package
//! (`python/rac/__init__.py`) wraps these with docstrings and dict/JSON conversions.
//!
//! Errors are Python exceptions carrying the Rust message (`ValueError` for bad input,
//! `OSError` for a URDF that cannot be read).
//!
//! The crate is also an rlib so that its conversions can be used from Rust; from Rust, use the
//! rac crates directly:
//!
//! ```no_run
//! // Python: `m = rac.Model.from_urdf("models/rv4f.urdf"); tau = m.rnea(q, v, a)`.
//! let spec = rac_experiment::RunSpec::paper_cycle(rac_experiment::Controller::RaPhysical, 1e-3, 1);
//! let json = serde_json::to_string(&spec)?;
//! assert!(json.contains("ra_physical"));
//! # Ok::<(), serde_json::Error>(())
//! ```

use nalgebra::{DMatrix, Matrix6xX};
use numpy::ndarray::{Array1, Array2};
use numpy::{IntoPyArray, PyArray1, PyArray2, PyReadonlyArray1};
use pyo3::exceptions::{PyOSError, PyValueError};
use pyo3::prelude::*;
use pyo3::types::PyDict;
use rac_dynamics::{
    Data, TaskSpaceConfig, aba, coriolis_matrix, crba, gravity, joint_torque_regressor,
    mass_matrix_inverse, rnea, task_space,
};
use rac_kinematics::{FrameId, Model, forward_kinematics, frame_jacobian_at};

fn value_error(e: impl std::fmt::Display) -> PyErr {
    PyValueError::new_err(e.to_string())
}

fn vector<'py>(py: Python<'py>, x: &[f64]) -> Bound<'py, PyArray1<f64>> {
    Array1::from_vec(x.to_vec()).into_pyarray(py)
}

fn matrix<'py>(py: Python<'py>, m: &DMatrix<f64>) -> Bound<'py, PyArray2<f64>> {
    Array2::from_shape_fn((m.nrows(), m.ncols()), |(r, c)| m[(r, c)]).into_pyarray(py)
}

fn matrix6<'py>(py: Python<'py>, m: &nalgebra::Matrix6<f64>) -> Bound<'py, PyArray2<f64>> {
    Array2::from_shape_fn((6, 6), |(r, c)| m[(r, c)]).into_pyarray(py)
}

fn matrix6x<'py>(py: Python<'py>, m: &Matrix6xX<f64>) -> Bound<'py, PyArray2<f64>> {
    Array2::from_shape_fn((6, m.ncols()), |(r, c)| m[(r, c)]).into_pyarray(py)
}

/// A robot model loaded from URDF, with its own dynamics workspace (one per object: use one
/// `Model` per thread).
#[pyclass(name = "Model", module = "rac")]
struct PyModel {
    model: Model,
    data: Data,
    kin: rac_kinematics::Data,
    jac: Matrix6xX<f64>,
}

impl PyModel {
    fn frame(&self, name: &str) -> PyResult<FrameId> {
        self.model.frame_id(name).map_err(value_error)
    }
}

#[pymethods]
impl PyModel {
    /// Loads a URDF file (meshes are not needed).
    #[staticmethod]
    fn from_urdf(path: std::path::PathBuf) -> PyResult<Self> {
        if !path.is_file() {
            return Err(PyOSError::new_err(format!(
                "no URDF file at {}",
                path.display()
            )));
        }
        let model = Model::from_urdf_path(&path).map_err(value_error)?;
        Ok(Self::wrap(model))
    }

    /// Loads a model from URDF text.
    #[staticmethod]
    fn from_urdf_string(text: &str) -> PyResult<Self> {
        let model = Model::from_urdf_str(text).map_err(value_error)?;
        Ok(Self::wrap(model))
    }

    /// Number of configuration coordinates.
    #[getter]
    fn nq(&self) -> usize {
        self.model.nq()
    }

    /// Number of velocity coordinates (joints).
    #[getter]
    fn nv(&self) -> usize {
        self.model.nv()
    }

    /// Joint names, in model order.
    #[getter]
    fn joint_names(&self) -> Vec<String> {
        self.model
            .joint_names()
            .into_iter()
            .map(str::to_owned)
            .collect()
    }

    /// Frame names (links and fixed frames).
    #[getter]
    fn frame_names(&self) -> Vec<String> {
        self.model.frames().iter().map(|f| f.name.clone()).collect()
    }

    /// The world placement of frame `frame` at `q` as a 4×4 homogeneous matrix.
    fn forward_kinematics<'py>(
        &mut self,
        py: Python<'py>,
        q: PyReadonlyArray1<'py, f64>,
        frame: &str,
    ) -> PyResult<Bound<'py, PyArray2<f64>>> {
        let f = self.frame(frame)?;
        forward_kinematics(&self.model, &mut self.kin, q.as_slice()?).map_err(value_error)?;
        let x = self.kin.world_from_frame(f);
        let (r, t) = (x.rotation, x.translation);
        Ok(Array2::from_shape_fn((4, 4), |(i, j)| match (i, j) {
            (3, 3) => 1.0,
            (3, _) => 0.0,
            (_, 3) => t[i],
            _ => r[(i, j)],
        })
        .into_pyarray(py))
    }

    /// The 6×nv Jacobian of frame `frame` at `q` (world-aligned, rows `[v; ω]`).
    fn frame_jacobian<'py>(
        &mut self,
        py: Python<'py>,
        q: PyReadonlyArray1<'py, f64>,
        frame: &str,
    ) -> PyResult<Bound<'py, PyArray2<f64>>> {
        let f = self.frame(frame)?;
        // The joints and this frame, no other frame (Pinocchio's computeFrameJacobian).
        frame_jacobian_at(&self.model, &mut self.kin, q.as_slice()?, f, &mut self.jac)
            .map_err(value_error)?;
        Ok(matrix6x(py, &self.jac))
    }

    /// Inverse dynamics `τ = M(q) a + C(q, v) v + g(q)`.
    fn rnea<'py>(
        &mut self,
        py: Python<'py>,
        q: PyReadonlyArray1<'py, f64>,
        v: PyReadonlyArray1<'py, f64>,
        a: PyReadonlyArray1<'py, f64>,
    ) -> PyResult<Bound<'py, PyArray1<f64>>> {
        self.vector_of(py, rnea, &q, &v, &a)
    }

    /// The joint-space mass matrix `M(q)` (CRBA).
    fn crba<'py>(
        &mut self,
        py: Python<'py>,
        q: PyReadonlyArray1<'py, f64>,
    ) -> PyResult<Bound<'py, PyArray2<f64>>> {
        self.matrix_of(py, crba, &q)
    }

    /// The Coriolis matrix `C(q, v)` (Pinocchio's convention: `Ṁ − 2C` skew).
    fn coriolis<'py>(
        &mut self,
        py: Python<'py>,
        q: PyReadonlyArray1<'py, f64>,
        v: PyReadonlyArray1<'py, f64>,
    ) -> PyResult<Bound<'py, PyArray2<f64>>> {
        let c = coriolis_matrix(&self.model, &mut self.data, q.as_slice()?, v.as_slice()?)
            .map_err(value_error)?;
        Ok(matrix(py, c))
    }

    /// The gravity torque `g(q)`.
    fn gravity<'py>(
        &mut self,
        py: Python<'py>,
        q: PyReadonlyArray1<'py, f64>,
    ) -> PyResult<Bound<'py, PyArray1<f64>>> {
        let g = gravity(&self.model, &mut self.data, q.as_slice()?).map_err(value_error)?;
        Ok(vector(py, g.as_slice()))
    }

    /// Forward dynamics `q̈ = M⁻¹(τ − C v − g)` (ABA).
    fn aba<'py>(
        &mut self,
        py: Python<'py>,
        q: PyReadonlyArray1<'py, f64>,
        v: PyReadonlyArray1<'py, f64>,
        tau: PyReadonlyArray1<'py, f64>,
    ) -> PyResult<Bound<'py, PyArray1<f64>>> {
        self.vector_of(py, aba, &q, &v, &tau)
    }

    /// The inverse mass matrix `M(q)⁻¹`.
    fn minv<'py>(
        &mut self,
        py: Python<'py>,
        q: PyReadonlyArray1<'py, f64>,
    ) -> PyResult<Bound<'py, PyArray2<f64>>> {
        self.matrix_of(py, mass_matrix_inverse, &q)
    }

    /// The joint-torque regressor `Y(q, v, a)` (nv × 10·nv): `τ = Y π` with π the bodies'
    /// inertial parameters.
    fn regressor<'py>(
        &mut self,
        py: Python<'py>,
        q: PyReadonlyArray1<'py, f64>,
        v: PyReadonlyArray1<'py, f64>,
        a: PyReadonlyArray1<'py, f64>,
    ) -> PyResult<Bound<'py, PyArray2<f64>>> {
        let y = joint_torque_regressor(
            &self.model,
            &mut self.data,
            q.as_slice()?,
            v.as_slice()?,
            a.as_slice()?,
        )
        .map_err(value_error)?;
        Ok(matrix(py, y))
    }

    /// The task-space bundle of frame `frame` at `(q, v)`: a dict with `placement` (4×4),
    /// `velocity` (6), `jacobian`, `jacobian_dot` (6×nv), `lambda`, `mu`, `j_inv` (6×6,
    /// 6-dof arms), `p` (6), `sigma_min`, `damped`.
    fn task_space<'py>(
        &mut self,
        py: Python<'py>,
        q: PyReadonlyArray1<'py, f64>,
        v: PyReadonlyArray1<'py, f64>,
        frame: &str,
    ) -> PyResult<Bound<'py, PyDict>> {
        let f = self.frame(frame)?;
        let t = task_space(
            &self.model,
            &mut self.data,
            f,
            q.as_slice()?,
            v.as_slice()?,
            &TaskSpaceConfig::default(),
        )
        .map_err(value_error)?;
        let d = PyDict::new(py);
        let (r, x) = (t.placement.rotation, t.placement.translation);
        let placement = Array2::from_shape_fn((4, 4), |(i, j)| match (i, j) {
            (3, 3) => 1.0,
            (3, _) => 0.0,
            (_, 3) => x[i],
            _ => r[(i, j)],
        });
        d.set_item("placement", placement.into_pyarray(py))?;
        d.set_item("velocity", vector(py, t.velocity.as_slice()))?;
        d.set_item("jacobian", matrix6x(py, &t.jacobian))?;
        d.set_item("jacobian_dot", matrix6x(py, &t.jacobian_dot))?;
        d.set_item("lambda", matrix6(py, &t.lambda))?;
        d.set_item("mu", matrix6(py, &t.mu))?;
        d.set_item("p", vector(py, t.p.as_slice()))?;
        d.set_item("j_inv", matrix6(py, &t.j_inv))?;
        d.set_item("sigma_min", t.sigma_min)?;
        d.set_item("damped", t.damped)?;
        Ok(d)
    }
}

/// A dynamics algorithm of three joint vectors giving a joint vector (RNEA, ABA).
type VectorOf3 = for<'d> fn(
    &Model,
    &'d mut Data,
    &[f64],
    &[f64],
    &[f64],
) -> Result<&'d nalgebra::DVector<f64>, rac_dynamics::Error>;
/// A dynamics algorithm of `q` giving a matrix (CRBA, M⁻¹).
type MatrixOfQ =
    for<'d> fn(&Model, &'d mut Data, &[f64]) -> Result<&'d DMatrix<f64>, rac_dynamics::Error>;

impl PyModel {
    fn vector_of<'py>(
        &mut self,
        py: Python<'py>,
        f: VectorOf3,
        x: &PyReadonlyArray1<'py, f64>,
        y: &PyReadonlyArray1<'py, f64>,
        z: &PyReadonlyArray1<'py, f64>,
    ) -> PyResult<Bound<'py, PyArray1<f64>>> {
        let out = f(
            &self.model,
            &mut self.data,
            x.as_slice()?,
            y.as_slice()?,
            z.as_slice()?,
        )
        .map_err(value_error)?;
        Ok(vector(py, out.as_slice()))
    }

    fn matrix_of<'py>(
        &mut self,
        py: Python<'py>,
        f: MatrixOfQ,
        q: &PyReadonlyArray1<'py, f64>,
    ) -> PyResult<Bound<'py, PyArray2<f64>>> {
        let m = f(&self.model, &mut self.data, q.as_slice()?).map_err(value_error)?;
        Ok(matrix(py, m))
    }

    fn wrap(model: Model) -> Self {
        let data = Data::new(&model);
        let kin = rac_kinematics::Data::new(&model);
        let jac = Matrix6xX::zeros(model.nv());
        Self {
            model,
            data,
            kin,
            jac,
        }
    }
}

/// The spec of the paper cycle for `controller` (a name such as `"ra_physical"`,
/// `"pd_gravity"`) at `period` seconds and `seed`, as JSON text.
#[pyfunction]
fn paper_cycle_json(controller: &str, period: f64, seed: u64) -> PyResult<String> {
    let ctl = controllers(&[controller.to_owned()])?[0];
    let spec = rac_experiment::RunSpec::paper_cycle(ctl, period, seed);
    spec.validate().map_err(value_error)?;
    serde_json::to_string(&spec).map_err(value_error)
}

/// The paper set-up, built on the first run and shared by every later one in the process (a
/// Ray worker's runs too): its joint references are computed once per period and duration
/// instead of once per run. Building it twice at once is harmless (one is kept).
fn setup() -> Result<&'static rac_experiment::PaperSetup, rac_experiment::Error> {
    static SETUP: std::sync::OnceLock<rac_experiment::PaperSetup> = std::sync::OnceLock::new();
    if let Some(s) = SETUP.get() {
        return Ok(s);
    }
    let built = rac_experiment::PaperSetup::rv4f()?;
    Ok(SETUP.get_or_init(|| built))
}

/// Runs one closed loop from a JSON spec (the GIL released meanwhile): returns the result
/// (spec, ρ, Λ_g, summary) as JSON text and the time series as a dict of NumPy arrays.
#[pyfunction]
fn run_json<'py>(py: Python<'py>, spec: &str) -> PyResult<(String, Bound<'py, PyDict>)> {
    let spec: rac_experiment::RunSpec =
        serde_json::from_str(spec).map_err(|e| PyValueError::new_err(format!("spec: {e}")))?;
    let (result, rec) = py
        .detach(|| setup()?.run_with_record(&spec))
        .map_err(value_error)?;
    let json = serde_json::to_string(&result).map_err(value_error)?;
    let series = PyDict::new(py);
    let n = rec.t.len();
    series.set_item("t", vector(py, &rec.t))?;
    series.set_item("pos_err_mm", vector(py, &rec.pos_err_mm))?;
    series.set_item("rot_err_deg", vector(py, &rec.rot_err_deg))?;
    series.set_item("contact_force", vector(py, &rec.contact_force))?;
    for (name, col, width) in [
        ("q", &rec.q, rec.nv),
        ("tau", &rec.tau, rec.nv),
        ("x", &rec.x, 6),
        ("x_ref", &rec.x_ref, 6),
        ("s", &rec.s, 6),
    ] {
        if col.len() == n * width {
            let a = Array2::from_shape_vec((n, width), col.clone()).map_err(value_error)?;
            series.set_item(name, a.into_pyarray(py))?;
        }
    }
    Ok((json, series))
}

/// Parses controller names (`"ra_physical"`, …).
fn controllers(names: &[String]) -> PyResult<Vec<rac_experiment::Controller>> {
    names
        .iter()
        .map(|n| {
            serde_json::from_value(serde_json::Value::String(n.clone())).map_err(|_| {
                let known: Vec<&str> = rac_experiment::Controller::ALL
                    .iter()
                    .map(|c| c.key())
                    .collect();
                PyValueError::new_err(format!(
                    "unknown controller `{n}` (known: {})",
                    known.join(", ")
                ))
            })
        })
        .collect()
}

/// The Monte Carlo design of the robustness study (`rac_experiment::MonteCarlo`) as JSON:
/// the defaults, or `design` (JSON of the same fields) instead.
#[pyfunction]
#[pyo3(signature = (design=None))]
fn monte_carlo_design_json(design: Option<&str>) -> PyResult<String> {
    let mc: rac_experiment::MonteCarlo = match design {
        Some(d) => {
            serde_json::from_str(d).map_err(|e| PyValueError::new_err(format!("design: {e}")))?
        }
        None => rac_experiment::MonteCarlo::default(),
    };
    serde_json::to_string(&mc).map_err(value_error)
}

/// `draws` seeded draws of the Monte Carlo design `design` (JSON, see
/// [`monte_carlo_design_json`]), each run by every controller of `controllers`: the specs, as a
/// JSON list in draw order.
#[pyfunction]
fn monte_carlo_json(
    design: &str,
    draws: usize,
    seed: u64,
    controllers_: Vec<String>,
) -> PyResult<String> {
    let mc: rac_experiment::MonteCarlo =
        serde_json::from_str(design).map_err(|e| PyValueError::new_err(format!("design: {e}")))?;
    let ctls = controllers(&controllers_)?;
    let specs = mc.sample(draws, seed, &ctls);
    for s in &specs {
        s.validate().map_err(value_error)?;
    }
    serde_json::to_string(&specs).map_err(value_error)
}

/// A 4×4 homogeneous matrix as a pose, refusing one whose rotation is not a rotation.
fn pose_of(m: &numpy::PyReadonlyArray2<'_, f64>) -> PyResult<rac_kinematics::Se3> {
    let a = m.as_array();
    if a.shape() != [4, 4] {
        return Err(PyValueError::new_err(format!(
            "a pose is a 4×4 homogeneous matrix, got shape {:?}",
            a.shape()
        )));
    }
    let r = nalgebra::Matrix3::from_fn(|i, j| a[[i, j]]);
    let t = nalgebra::Vector3::new(a[[0, 3]], a[[1, 3]], a[[2, 3]]);
    let orthonormal = (r.transpose() * r - nalgebra::Matrix3::identity()).norm() < 1e-6;
    if !(r.iter().chain(t.iter()).all(|x| x.is_finite()) && orthonormal && r.determinant() > 0.0) {
        return Err(PyValueError::new_err(
            "the pose's rotation block must be finite, orthonormal and proper",
        ));
    }
    Ok(rac_kinematics::Se3::new(r, t))
}

fn vector6(x: Option<PyReadonlyArray1<'_, f64>>, what: &str) -> PyResult<nalgebra::Vector6<f64>> {
    match x {
        None => Ok(nalgebra::Vector6::zeros()),
        Some(x) => {
            let s = x.as_slice()?;
            if s.len() != 6 {
                return Err(PyValueError::new_err(format!(
                    "{what} has {} entries, 6 expected",
                    s.len()
                )));
            }
            Ok(nalgebra::Vector6::from_column_slice(s))
        }
    }
}

/// The physical estimator of an unknown payload at a tool frame (`rac_estimation`, with the
/// settings of `rac_experiment::estimators::payload`: Table 1's cut-off, α and forgetting,
/// joint friction estimated); with `wrench=True`, also the external wrench at the tool
/// (`rac_experiment::estimators::payload_with_wrench`), which a `TaskController` fed by it
/// feeds forward.
#[pyclass(name = "PayloadEstimator", module = "rac")]
struct PyPayloadEstimator {
    est: rac_estimation::PhysicalEstimator,
}

#[pymethods]
impl PyPayloadEstimator {
    /// An estimator for `model`'s frame `tip`, sampled every `period` seconds; `wrench`:
    /// estimate the external wrench at `tip` too.
    #[new]
    #[pyo3(signature = (model, tip, period=1e-3, wrench=false))]
    fn new(model: &PyModel, tip: &str, period: f64, wrench: bool) -> PyResult<Self> {
        let f = model.frame(tip)?;
        let cfg = if wrench {
            rac_experiment::estimators::payload_with_wrench(f, period)
        } else {
            rac_experiment::estimators::payload(f, period)
        };
        let est =
            rac_estimation::PhysicalEstimator::new(&model.model, &cfg).map_err(value_error)?;
        Ok(Self { est })
    }

    /// One sample of measured joint positions, velocities and torques. Returns a dict:
    /// `rejected`, `implausible`, `frozen`, `projected` (parameters clamped to their
    /// bounds), `excitation` (Eq. 26). A rejected sample leaves the estimator as it was.
    fn update<'py>(
        &mut self,
        py: Python<'py>,
        q: PyReadonlyArray1<'py, f64>,
        v: PyReadonlyArray1<'py, f64>,
        tau: PyReadonlyArray1<'py, f64>,
    ) -> PyResult<Bound<'py, PyDict>> {
        let s = self
            .est
            .update(q.as_slice()?, v.as_slice()?, tau.as_slice()?)
            .map_err(value_error)?;
        let d = PyDict::new(py);
        d.set_item("rejected", s.update.rejected)?;
        d.set_item("implausible", s.update.implausible)?;
        d.set_item("frozen", s.update.frozen)?;
        d.set_item("projected", s.update.projected)?;
        d.set_item("excitation", s.excitation)?;
        Ok(d)
    }

    /// The raw parameter estimates (the payload's ten inertial parameters, then per joint the
    /// viscous and the Coulomb friction).
    #[getter]
    fn parameters<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray1<f64>> {
        vector(py, self.est.parameters().as_slice())
    }

    /// The external wrench estimate at the tool (world-aligned `[force; moment]`, N and
    /// N·m: what the drives supply against the environment), or `None` without `wrench=True`.
    #[getter]
    fn wrench<'py>(&self, py: Python<'py>) -> Option<Bound<'py, PyArray1<f64>>> {
        self.est.wrench().map(|w| vector(py, w.as_slice()))
    }

    /// The payload estimate: `(mass kg, COM in the tool frame m)`.
    #[getter]
    fn payload(&self) -> Option<(f64, [f64; 3])> {
        self.est
            .payload()
            .map(|p| (p.mass, [p.com.x, p.com.y, p.com.z]))
    }
}

/// The paper's per-axis estimator (Eqs. 18–26: `F_k = M_k ẍ_k + C_k ẋ_k + G_k` on every task
/// axis, 18 parameters) with Table 1's cut-off and α (`rac_experiment::estimators::paper`),
/// starting from the model's task inertia at the design pose `q_ref`.
#[pyclass(name = "PaperEstimator", module = "rac")]
struct PyPaperEstimator {
    est: rac_estimation::PaperEstimator,
}

#[pymethods]
impl PyPaperEstimator {
    /// An estimator for `model`'s frame `tip` around `q_ref`, sampled every `period` s.
    #[new]
    #[pyo3(signature = (model, tip, q_ref, period=1e-3))]
    fn new(
        model: &PyModel,
        tip: &str,
        q_ref: PyReadonlyArray1<'_, f64>,
        period: f64,
    ) -> PyResult<Self> {
        let f = model.frame(tip)?;
        let cfg = rac_experiment::estimators::paper(&model.model, f, q_ref.as_slice()?, period)
            .map_err(value_error)?;
        let est = rac_estimation::PaperEstimator::new(&cfg).map_err(value_error)?;
        Ok(Self { est })
    }

    /// One sample of the task velocity `ẋ` and the task force `F` the joints applied (6 each;
    /// e.g. `J⁻ᵀτ`). Returns a dict: `rejected`, `implausible`, `frozen`, `projected`,
    /// `excitation`. A rejected sample leaves the estimator as it was.
    fn update<'py>(
        &mut self,
        py: Python<'py>,
        xdot: PyReadonlyArray1<'py, f64>,
        force: PyReadonlyArray1<'py, f64>,
    ) -> PyResult<Bound<'py, PyDict>> {
        let x = vector6(Some(xdot), "xdot")?;
        let f = vector6(Some(force), "force")?;
        let s = self.est.update(&x, &f);
        let d = PyDict::new(py);
        d.set_item("rejected", s.update.rejected)?;
        d.set_item("implausible", s.update.implausible)?;
        d.set_item("frozen", s.update.frozen)?;
        d.set_item("projected", s.update.projected)?;
        d.set_item("excitation", s.excitation)?;
        Ok(d)
    }

    /// The 18 estimates `[M_1…M_6, C_1…C_6, G_1…G_6]` (axes `[x, y, z, rx, ry, rz]`).
    #[getter]
    fn parameters<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray1<f64>> {
        vector(py, self.est.parameters().as_slice())
    }
}

/// A task-space controller of one tool frame: the robust adaptive law or a baseline, with the
/// gains of the equal-feedback budget `rac_experiment` derives for the model (`preset`
/// `"suited"`, `"discrete"`, `"table1"`, …) at the control period and the design pose.
#[pyclass(name = "TaskController", module = "rac")]
struct PyTaskController {
    ctl: rac_control::TaskController,
}

#[pymethods]
impl PyTaskController {
    /// A controller of `model`'s frame `tip`: `controller` as in specs (`"ra_physical"`,
    /// `"pd_gravity"`, …; which estimator feeds it is the caller's: pass one to `step`),
    /// gains derived at `period` around the design pose `q_ref` (default: the model at
    /// zero), `preset` one of `suited`, `suited_per_axis`, `discrete`, `continuous`, `table1`.
    #[new]
    #[pyo3(signature = (model, tip, controller="ra_nominal", period=1e-3, q_ref=None, preset="suited"))]
    fn new(
        model: &PyModel,
        tip: &str,
        controller: &str,
        period: f64,
        q_ref: Option<PyReadonlyArray1<'_, f64>>,
        preset: &str,
    ) -> PyResult<Self> {
        let f = model.frame(tip)?;
        let ctl = controllers(&[controller.to_owned()])?[0];
        let preset: rac_experiment::Preset =
            serde_json::from_value(serde_json::Value::String(preset.to_owned()))
                .map_err(|_| PyValueError::new_err(format!("unknown preset `{preset}`")))?;
        let q_ref: Vec<f64> = match &q_ref {
            Some(q) => q.as_slice()?.to_vec(),
            None => vec![0.0; model.model.nq()],
        };
        let budget = rac_experiment::Budget::new(&model.model, f, &q_ref, period, preset)
            .map_err(value_error)?;
        let cfg = rac_control::ControllerConfig {
            law: budget.law(ctl),
            task: TaskSpaceConfig::default(),
            torque_limits: true,
            state: preset.state(period),
        };
        let ctl = rac_control::TaskController::new(&model.model, f, cfg).map_err(value_error)?;
        Ok(Self { ctl })
    }

    /// One tick from measured `q`, `v` and the reference pose (4×4), twist and acceleration
    /// (6 each, world-aligned `[linear; angular]`, default zero); with `estimator` (a
    /// `PayloadEstimator`: its bodies and friction; a `PaperEstimator`: its task model), its
    /// model feeds the law's feed-forward. Returns the joint torque.
    /// A rejected tick raises `ValueError`, and `torque` then holds the safe torque.
    #[pyo3(signature = (q, v, pose, twist=None, accel=None, estimator=None))]
    // The Python signature: keyword arguments with defaults, one Rust parameter each.
    #[allow(clippy::too_many_arguments)]
    fn step<'py>(
        &mut self,
        py: Python<'py>,
        q: PyReadonlyArray1<'py, f64>,
        v: PyReadonlyArray1<'py, f64>,
        pose: numpy::PyReadonlyArray2<'py, f64>,
        twist: Option<PyReadonlyArray1<'py, f64>>,
        accel: Option<PyReadonlyArray1<'py, f64>>,
        estimator: Option<Bound<'py, PyAny>>,
    ) -> PyResult<Bound<'py, PyArray1<f64>>> {
        let reference = rac_control::TaskReference {
            pose: pose_of(&pose)?,
            twist: vector6(twist, "twist")?,
            accel: vector6(accel, "accel")?,
        };
        let payload = match &estimator {
            Some(e) => e.extract::<PyRef<'py, PyPayloadEstimator>>().ok(),
            None => None,
        };
        let paper_model = match &estimator {
            Some(e) if payload.is_none() => Some(
                e.extract::<PyRef<'py, PyPaperEstimator>>()
                    .map_err(|_| {
                        PyValueError::new_err("estimator: a PayloadEstimator or a PaperEstimator")
                    })?
                    .est
                    .model(),
            ),
            _ => None,
        };
        let source = match (&payload, &paper_model) {
            (_, Some(m)) => rac_control::ModelSource::Task(m),
            (Some(e), None) => rac_experiment::physical_model_source(&e.est),
            (None, None) => rac_control::ModelSource::Nominal,
        };
        let tau = self
            .ctl
            .step(q.as_slice()?, v.as_slice()?, &reference, source)
            .map_err(value_error)?;
        Ok(vector(py, tau.as_slice()))
    }

    /// The last torque (the law's, or the safe torque after a rejected tick).
    #[getter]
    fn torque<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray1<f64>> {
        vector(py, self.ctl.torque().as_slice())
    }

    /// The last tick's diagnostics: `e`, `e_dot`, `s`, `force`, `robust_force` (6 each),
    /// `lyapunov`, `sigma_min`, `damped`, `safe_output`, `torque_saturated` (bit mask).
    #[getter]
    fn diagnostics<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyDict>> {
        let g = self.ctl.diagnostics();
        let d = PyDict::new(py);
        d.set_item("e", vector(py, g.e.as_slice()))?;
        d.set_item("e_dot", vector(py, g.e_dot.as_slice()))?;
        d.set_item("s", vector(py, g.s.as_slice()))?;
        d.set_item("force", vector(py, g.force.as_slice()))?;
        d.set_item("robust_force", vector(py, g.robust_force.as_slice()))?;
        d.set_item("lyapunov", g.lyapunov)?;
        d.set_item("sigma_min", g.sigma_min)?;
        d.set_item("damped", g.damped)?;
        d.set_item("safe_output", g.safe_output)?;
        d.set_item("torque_saturated", g.torque_saturated)?;
        Ok(d)
    }
}

/// The `rac._rac` extension module.
#[pymodule]
fn _rac(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add_class::<PyModel>()?;
    m.add_class::<PyTaskController>()?;
    m.add_class::<PyPayloadEstimator>()?;
    m.add_class::<PyPaperEstimator>()?;
    m.add_function(wrap_pyfunction!(paper_cycle_json, m)?)?;
    m.add_function(wrap_pyfunction!(run_json, m)?)?;
    m.add_function(wrap_pyfunction!(monte_carlo_design_json, m)?)?;
    m.add_function(wrap_pyfunction!(monte_carlo_json, m)?)?;
    Ok(())
}
