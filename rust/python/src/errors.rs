//! The exceptions demcfd raises, defined here once — `demcfd.errors` re-exports them — and
//! the binding's error type, through which a core error becomes its exception with `?`.
//!
//!     DemcfdError(Exception)
//!     ├── InputError(DemcfdError, ValueError)      a value outside its range, named
//!     │   └── TimeStepError(InputError)            Δt above the contact's stability limit
//!     └── StabilityError(DemcfdError, RuntimeError) a run went unstable (step, stage, where)
//!
//! The classes are made with Python's `type` (an exception class with two bases, as
//! `InputError` needs, cannot be declared with `create_exception!`).

use demcfd_core::DemError;
use pyo3::exceptions::{PyException, PyRuntimeError, PyValueError};
use pyo3::prelude::*;
use pyo3::sync::PyOnceLock;
use pyo3::types::{PyDict, PyTuple, PyType};

/// The four exception classes.
struct Classes {
    base: Py<PyType>,
    input: Py<PyType>,
    time_step: Py<PyType>,
    stability: Py<PyType>,
}

static CLASSES: PyOnceLock<Classes> = PyOnceLock::new();

/// A class `name` of module `demcfd.errors` with docstring `doc` and `bases`.
fn new_class<'py>(py: Python<'py>, name: &str, doc: &str, bases: &[Bound<'py, PyType>]) -> PyResult<Py<PyType>> {
    let namespace = PyDict::new(py);
    namespace.set_item("__doc__", doc)?;
    namespace.set_item("__module__", "demcfd.errors")?;
    let class = py
        .get_type::<PyType>()
        .call1((name, PyTuple::new(py, bases)?, namespace))?;
    Ok(class.cast_into::<PyType>()?.unbind())
}

fn classes(py: Python<'_>) -> PyResult<&Classes> {
    CLASSES.get_or_try_init(py, || {
        let base = new_class(
            py,
            "DemcfdError",
            "Base class of every error raised by demcfd.",
            &[py.get_type::<PyException>()],
        )?;
        let input = new_class(
            py,
            "InputError",
            "A value given by the user is outside its allowed range; the message names the\n\
             field and the range.",
            &[base.bind(py).clone(), py.get_type::<PyValueError>()],
        )?;
        let time_step = new_class(
            py,
            "TimeStepError",
            "The time step exceeds the stability limit of the contact law; the message gives\n\
             the critical value and the contact time.",
            &[input.bind(py).clone()],
        )?;
        let stability = new_class(
            py,
            "StabilityError",
            "A run went unstable; the message names the step, the stage and the particle or\n\
             cell.",
            &[base.bind(py).clone(), py.get_type::<PyRuntimeError>()],
        )?;
        Ok(Classes {
            base,
            input,
            time_step,
            stability,
        })
    })
}

/// Adds the exception classes to the module `m` (`demcfd._core`).
pub fn add_classes(m: &Bound<'_, PyModule>) -> PyResult<()> {
    let py = m.py();
    let c = classes(py)?;
    m.add("DemcfdError", c.base.bind(py))?;
    m.add("InputError", c.input.bind(py))?;
    m.add("TimeStepError", c.time_step.bind(py))?;
    m.add("StabilityError", c.stability.bind(py))?;
    Ok(())
}

/// An error of the binding: a core error, raised as its demcfd exception, or a Python one
/// passed on as it is.
pub enum Error {
    /// From the engine.
    Core(DemError),
    /// From Python (a failed conversion, an interrupt).
    Python(PyErr),
}

/// The result of a binding call.
pub type Result<T> = std::result::Result<T, Error>;

impl From<DemError> for Error {
    fn from(err: DemError) -> Self {
        Error::Core(err)
    }
}

impl From<PyErr> for Error {
    fn from(err: PyErr) -> Self {
        Error::Python(err)
    }
}

impl From<Error> for PyErr {
    fn from(err: Error) -> PyErr {
        let err = match err {
            Error::Python(err) => return err,
            Error::Core(err) => err,
        };
        Python::attach(|py| {
            let message = err.to_string();
            let class = classes(py).map(|c| match &err {
                DemError::InvalidInput { .. } => c.input.bind(py).clone(),
                DemError::TimeStepTooLarge { .. } => c.time_step.bind(py).clone(),
                DemError::Unstable { .. } => c.stability.bind(py).clone(),
            });
            match class {
                Ok(class) => PyErr::from_type(class, message),
                Err(failed) => failed,
            }
        })
    }
}

/// The InputError of `field`: what was wrong (`problem`) and what is `allowed`.
pub fn invalid(field: &str, problem: String, allowed: &str) -> Error {
    Error::Core(DemError::invalid(field, problem, allowed))
}
