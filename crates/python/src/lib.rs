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
//! let json = serde_json::to_string(&spec).expect("a spec serialises");
//! assert!(json.contains("ra_physical"));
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
use rac_kinematics::{FrameId, Model, forward_kinematics, frame_jacobian};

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
        forward_kinematics(&self.model, &mut self.kin, q.as_slice()?).map_err(value_error)?;
        frame_jacobian(&self.model, &self.kin, f, &mut self.jac).map_err(value_error)?;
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
        let t = rnea(
            &self.model,
            &mut self.data,
            q.as_slice()?,
            v.as_slice()?,
            a.as_slice()?,
        )
        .map_err(value_error)?;
        Ok(vector(py, t.as_slice()))
    }

    /// The joint-space mass matrix `M(q)` (CRBA).
    fn crba<'py>(
        &mut self,
        py: Python<'py>,
        q: PyReadonlyArray1<'py, f64>,
    ) -> PyResult<Bound<'py, PyArray2<f64>>> {
        let m = crba(&self.model, &mut self.data, q.as_slice()?).map_err(value_error)?;
        Ok(matrix(py, m))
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
        let a = aba(
            &self.model,
            &mut self.data,
            q.as_slice()?,
            v.as_slice()?,
            tau.as_slice()?,
        )
        .map_err(value_error)?;
        Ok(vector(py, a.as_slice()))
    }

    /// The inverse mass matrix `M(q)⁻¹`.
    fn minv<'py>(
        &mut self,
        py: Python<'py>,
        q: PyReadonlyArray1<'py, f64>,
    ) -> PyResult<Bound<'py, PyArray2<f64>>> {
        let m =
            mass_matrix_inverse(&self.model, &mut self.data, q.as_slice()?).map_err(value_error)?;
        Ok(matrix(py, m))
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

impl PyModel {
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

/// Runs one closed loop from a JSON spec (the GIL released meanwhile): returns the result
/// (spec, ρ, Λ_g, summary) as JSON text and the time series as a dict of NumPy arrays.
#[pyfunction]
fn run_json<'py>(py: Python<'py>, spec: &str) -> PyResult<(String, Bound<'py, PyDict>)> {
    let spec: rac_experiment::RunSpec =
        serde_json::from_str(spec).map_err(|e| PyValueError::new_err(format!("spec: {e}")))?;
    let (result, rec) = py
        .detach(|| {
            let setup = rac_experiment::PaperSetup::rv4f()?;
            setup.run_with_record(&spec)
        })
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

/// The `rac._rac` extension module.
#[pymodule]
fn _rac(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add_class::<PyModel>()?;
    m.add_function(wrap_pyfunction!(paper_cycle_json, m)?)?;
    m.add_function(wrap_pyfunction!(run_json, m)?)?;
    m.add_function(wrap_pyfunction!(monte_carlo_design_json, m)?)?;
    m.add_function(wrap_pyfunction!(monte_carlo_json, m)?)?;
    Ok(())
}
