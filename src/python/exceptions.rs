//! The Python exception tree, declared once (polars' `exceptions.rs`), and the single mapping
//! from [`crate::Error`] to it.

use pyo3::create_exception;
use pyo3::exceptions::PyException;
use pyo3::PyErr;

use crate::Error;

create_exception!(skintouch, SkinTouchError, PyException, "Base of every error skintouch reports.");
create_exception!(
    skintouch,
    StageError,
    SkinTouchError,
    "The input file: missing, not a stage, nothing to simulate."
);
create_exception!(
    skintouch,
    SchemaError,
    SkinTouchError,
    "A skintouch attribute: out of range, wrong type or length."
);
create_exception!(skintouch, GeometryError, SkinTouchError, "A mesh or collider that cannot be used.");
create_exception!(
    skintouch,
    TextureError,
    SkinTouchError,
    "A texture that is missing, unreadable or unusable."
);
create_exception!(skintouch, OutputError, SkinTouchError, "The output path cannot be written.");
create_exception!(
    skintouch,
    InternalError,
    SkinTouchError,
    "A bug in skintouch, not in the input: its Python and its engine disagree."
);

impl From<Error> for PyErr {
    fn from(error: Error) -> PyErr {
        let message = error.to_string();
        match error {
            Error::Geometry { .. } => GeometryError::new_err(message),
            Error::Texture { .. } => TextureError::new_err(message),
            Error::Parameter { .. } => SchemaError::new_err(message),
            Error::Shape { .. } => InternalError::new_err(message),
        }
    }
}
