//! `cvq._core.Camera`, `segment_ball` and the frame helpers: conversions of arrays and errors
//! only, the geometry lives in `crate::vision`. The docstrings come from `python/cvq/_core.pyi`.

use nalgebra::{Matrix3, Point2, Point3, Vector2};
use numpy::ndarray::Array2;
use numpy::{
    IntoPyArray, PyArray1, PyArray2, PyArray3, PyArrayMethods, PyUntypedArray,
    PyUntypedArrayMethods,
};
use pyo3::exceptions::PyTypeError;
use pyo3::prelude::*;

use super::{rows_out, Floats};
use crate::input::{shape_str, ArrayRef, Layout};
use crate::vision::{self, BallImage, Camera, CameraParams, PanelImage, PixelBox, Window};

/// What Python's `cvq.camera.BallImage` is built from: (centroid, area, visible, fully_in_view).
type BallTuple = ((f64, f64), f64, bool, bool);

fn ball_tuple(b: BallImage) -> BallTuple {
    (
        (b.centroid.x, b.centroid.y),
        b.area,
        b.visible,
        b.fully_in_view,
    )
}

/// What Python's `cvq.envs.camera.GoalImage` is built from: (centroid, area, width, visible,
/// fully_in_view).
type PanelTuple = ((f64, f64), f64, f64, bool, bool);

fn panel_tuple(g: PanelImage) -> PanelTuple {
    (
        (g.centroid.x, g.centroid.y),
        g.area,
        g.width,
        g.visible,
        g.fully_in_view,
    )
}

/// What Python's `cvq.envs.camera.Window` is built from: (x0, y0, width, height, inside).
type WindowTuple = (usize, usize, usize, usize, bool);

/// pybullet's `getMatrixFromQuaternion` result (row-major) as a matrix.
fn rotation(m: [f64; 9]) -> Matrix3<f64> {
    Matrix3::from_row_slice(&m)
}

/// A per-point map of the core over a user's points, back as `(width,)` or `(B, width)`.
fn per_point<'py>(
    py: Python<'py>,
    p_robot: &Bound<'py, PyAny>,
    width: usize,
    f: impl FnOnce(ArrayRef) -> crate::error::Result<(Vec<f64>, Layout)>,
) -> PyResult<Bound<'py, PyAny>> {
    let (v, layout) = f(Floats::new(p_robot, "p_robot")?.view())?;
    rows_out(py, v, layout, width)
}

fn matrix_out<'py>(py: Python<'py>, m: &Matrix3<f64>) -> Bound<'py, PyArray2<f64>> {
    Array2::from_shape_fn((3, 3), |(i, j)| m[(i, j)]).into_pyarray(py)
}

#[doc = pydoc!("Camera")]
#[pyclass(name = "Camera", module = "cvq._core", frozen, eq)]
#[derive(PartialEq)]
pub struct PyCamera {
    inner: Camera,
    #[doc = pydoc!("Camera.width")]
    #[pyo3(get)]
    width: i64,
    #[doc = pydoc!("Camera.height")]
    #[pyo3(get)]
    height: i64,
    #[doc = pydoc!("Camera.half_angle_x_deg")]
    #[pyo3(get)]
    half_angle_x_deg: f64,
    #[doc = pydoc!("Camera.half_angle_y_deg")]
    #[pyo3(get)]
    half_angle_y_deg: f64,
    #[doc = pydoc!("Camera.tilt_deg")]
    #[pyo3(get)]
    tilt_deg: f64,
    #[doc = pydoc!("Camera.ball_radius")]
    #[pyo3(get)]
    ball_radius: f64,
    #[doc = pydoc!("Camera.goal_distance")]
    #[pyo3(get)]
    goal_distance: f64,
    #[doc = pydoc!("Camera.camera_x")]
    #[pyo3(get)]
    camera_x: f64,
    #[doc = pydoc!("Camera.near")]
    #[pyo3(get)]
    near: f64,
    #[doc = pydoc!("Camera.far")]
    #[pyo3(get)]
    far: f64,
    #[doc = pydoc!("Camera.fx")]
    #[pyo3(get)]
    fx: f64,
    #[doc = pydoc!("Camera.fy")]
    #[pyo3(get)]
    fy: f64,
    #[doc = pydoc!("Camera.cx")]
    #[pyo3(get)]
    cx: f64,
    #[doc = pydoc!("Camera.cy")]
    #[pyo3(get)]
    cy: f64,
    #[doc = pydoc!("Camera.camera_height")]
    #[pyo3(get)]
    camera_height: f64,
}

#[pymethods]
impl PyCamera {
    #[new]
    #[pyo3(
        text_signature = "(width=256, height=220, half_angle_x_deg=35.0, half_angle_y_deg=30.0, \
        tilt_deg=23.5, ball_radius=0.11, goal_distance=0.5, camera_x=0.0, near=0.01, far=20.0)"
    )]
    #[pyo3(signature = (
        width = CameraParams::default().width,
        height = CameraParams::default().height,
        half_angle_x_deg = CameraParams::default().half_angle_x_deg,
        half_angle_y_deg = CameraParams::default().half_angle_y_deg,
        tilt_deg = CameraParams::default().tilt_deg,
        ball_radius = CameraParams::default().ball_radius,
        goal_distance = CameraParams::default().goal_distance,
        camera_x = CameraParams::default().camera_x,
        near = CameraParams::default().near,
        far = CameraParams::default().far,
    ))]
    #[allow(clippy::too_many_arguments)]
    fn new(
        width: i64,
        height: i64,
        half_angle_x_deg: f64,
        half_angle_y_deg: f64,
        tilt_deg: f64,
        ball_radius: f64,
        goal_distance: f64,
        camera_x: f64,
        near: f64,
        far: f64,
    ) -> PyResult<Self> {
        let params = CameraParams {
            width,
            height,
            half_angle_x_deg,
            half_angle_y_deg,
            tilt_deg,
            ball_radius,
            goal_distance,
            camera_x,
            near,
            far,
        };
        let inner = Camera::new(params)?;
        Ok(PyCamera {
            fx: inner.fx(),
            fy: inner.fy(),
            cx: inner.cx(),
            cy: inner.cy(),
            camera_height: inner.camera_height(),
            inner,
            width,
            height,
            half_angle_x_deg,
            half_angle_y_deg,
            tilt_deg,
            ball_radius,
            goal_distance,
            camera_x,
            near,
            far,
        })
    }

    #[doc = pydoc!("Camera.position")]
    #[getter]
    fn position<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray1<f64>> {
        PyArray1::from_slice(py, self.inner.pose().translation.vector.as_slice())
    }
    #[doc = pydoc!("Camera.rotation")]
    #[getter]
    fn rotation<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray2<f64>> {
        matrix_out(py, self.inner.robot_to_camera().rotation.matrix())
    }
    #[doc = pydoc!("Camera.intrinsics")]
    #[getter]
    fn intrinsics<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray2<f64>> {
        matrix_out(py, self.inner.intrinsics())
    }

    #[doc = pydoc!("Camera.robot_to_camera")]
    fn robot_to_camera<'py>(
        &self,
        py: Python<'py>,
        p_robot: &Bound<'py, PyAny>,
    ) -> PyResult<Bound<'py, PyAny>> {
        per_point(py, p_robot, 3, |p| self.inner.to_camera_of(p))
    }

    #[doc = pydoc!("Camera.project_point")]
    fn project_point<'py>(
        &self,
        py: Python<'py>,
        p_robot: &Bound<'py, PyAny>,
    ) -> PyResult<Bound<'py, PyAny>> {
        per_point(py, p_robot, 2, |p| self.inner.project_point_of(p))
    }

    #[doc = pydoc!("Camera.project_ball")]
    fn project_ball(&self, ball_robot: [f64; 3]) -> BallTuple {
        ball_tuple(self.inner.project_ball(&Point3::from(ball_robot)))
    }

    #[doc = pydoc!("Camera.rasterise")]
    #[pyo3(signature = (ball_camera, r#box = None))]
    fn rasterise(&self, ball_camera: [f64; 3], r#box: Option<[f64; 4]>) -> BallTuple {
        let bounds = r#box.map(|[u_min, u_max, v_min, v_max]| PixelBox {
            u_min,
            u_max,
            v_min,
            v_max,
        });
        ball_tuple(self.inner.rasterise(&Point3::from(ball_camera), bounds))
    }

    #[doc = pydoc!("Camera.project_panel")]
    #[pyo3(signature = (base_position, base_rotation, corners_world, base_height = 0.0))]
    fn project_panel(
        &self,
        base_position: [f64; 3],
        base_rotation: [f64; 9],
        corners_world: Vec<[f64; 3]>,
        base_height: f64,
    ) -> PanelTuple {
        let corners: Vec<Point3<f64>> = corners_world.into_iter().map(Point3::from).collect();
        panel_tuple(self.inner.project_panel(
            &Point3::from(base_position),
            &rotation(base_rotation),
            base_height,
            &corners,
        ))
    }

    #[doc = pydoc!("Camera.view_matrix")]
    #[pyo3(signature = (base_position, base_rotation, base_height = 0.0))]
    fn view_matrix(
        &self,
        base_position: [f64; 3],
        base_rotation: [f64; 9],
        base_height: f64,
    ) -> Vec<f64> {
        let v = self.inner.view_matrix(
            &Point3::from(base_position),
            &rotation(base_rotation),
            base_height,
        );
        v.as_slice().to_vec()
    }

    #[doc = pydoc!("Camera.projection_matrix")]
    #[pyo3(signature = (pixel_centres = true))]
    fn projection_matrix(&self, pixel_centres: bool) -> Vec<f64> {
        self.inner
            .projection_matrix(pixel_centres)
            .as_slice()
            .to_vec()
    }

    #[doc = pydoc!("Camera.ball_window")]
    #[pyo3(signature = (ball_robot, margin = 2.0))]
    fn ball_window(&self, ball_robot: [f64; 3], margin: f64) -> PyResult<Option<WindowTuple>> {
        let w = self.inner.ball_window(&Point3::from(ball_robot), margin)?;
        Ok(w.map(|w| (w.x0, w.y0, w.width, w.height, w.inside)))
    }

    #[doc = pydoc!("Camera.ball_out_of_sight")]
    #[pyo3(signature = (ball_robot, margin = 2.0))]
    fn ball_out_of_sight(&self, ball_robot: [f64; 3], margin: f64) -> PyResult<bool> {
        Ok(self
            .inner
            .ball_out_of_sight(&Point3::from(ball_robot), margin)?)
    }

    #[doc = pydoc!("Camera.window_projection")]
    #[pyo3(signature = (window, pixel_centres = true))]
    fn window_projection(&self, window: [i64; 4], pixel_centres: bool) -> PyResult<Vec<f64>> {
        let [x0, y0, w, h] = window;
        let p = self
            .inner
            .window_projection(&Window::from_corner(x0, y0, w, h)?, pixel_centres)?;
        Ok(p.as_slice().to_vec())
    }

    #[allow(clippy::type_complexity)]
    fn __getnewargs__(&self) -> (i64, i64, f64, f64, f64, f64, f64, f64, f64, f64) {
        let p = self.inner.params();
        (
            p.width,
            p.height,
            p.half_angle_x_deg,
            p.half_angle_y_deg,
            p.tilt_deg,
            p.ball_radius,
            p.goal_distance,
            p.camera_x,
            p.near,
            p.far,
        )
    }

    fn __repr__(&self) -> String {
        let (w, h, ax, ay, tilt, r, goal, x, near, far) = self.__getnewargs__();
        format!(
            "Camera(width={w}, height={h}, half_angle_x_deg={ax:?}, half_angle_y_deg={ay:?}, \
             tilt_deg={tilt:?}, ball_radius={r:?}, goal_distance={goal:?}, camera_x={x:?}, \
             near={near:?}, far={far:?})"
        )
    }
}

/// A user's image as a 3-D uint8 array, or the TypeError that says what it was.
fn image_arg<'py>(rgb: &Bound<'py, PyAny>) -> PyResult<Bound<'py, PyArray3<u8>>> {
    rgb.cast::<PyArray3<u8>>().cloned().map_err(|_| {
        let got = match rgb.cast::<PyUntypedArray>() {
            Ok(a) => format!("a {} array of shape {}", a.dtype(), shape_str(a.shape())),
            Err(_) => format!("{}", rgb.get_type()),
        };
        PyTypeError::new_err(format!(
            "rgb: expected an (H, W, 3) or (H, W, 4) uint8 numpy array, got {}",
            got
        ))
    })
}

#[doc = pydoc!("segment_ball")]
#[pyfunction]
fn segment_ball(rgb: &Bound<'_, PyAny>) -> PyResult<BallTuple> {
    let image = image_arg(rgb)?.readonly();
    Ok(ball_tuple(vision::segment_ball(image.as_array())?))
}

#[doc = pydoc!("segment_window")]
#[pyfunction]
fn segment_window(
    rgb: &Bound<'_, PyAny>,
    window: [i64; 4],
    frame: [i64; 2],
) -> PyResult<(BallTuple, bool)> {
    let image = image_arg(rgb)?.readonly();
    let [x0, y0, w, h] = window;
    let window = Window::from_corner(x0, y0, w, h)?;
    let [fw, fh] = frame;
    let frame = Window::from_corner(0, 0, fw, fh)?;
    let (ball, edge) =
        vision::segment_window(image.as_array(), &window, frame.width, frame.height)?;
    Ok((ball_tuple(ball), edge))
}

#[doc = pydoc!("ball_in_robot_frame")]
#[pyfunction]
#[pyo3(signature = (base_position, base_rotation, ball_position, base_height = 0.0))]
fn ball_in_robot_frame(
    base_position: [f64; 3],
    base_rotation: [f64; 9],
    ball_position: [f64; 3],
    base_height: f64,
) -> (f64, f64, f64) {
    let p = vision::ball_in_robot_frame(
        &Point3::from(base_position),
        &rotation(base_rotation),
        &Point3::from(ball_position),
        base_height,
    );
    (p.x, p.y, p.z)
}

#[doc = pydoc!("planar_to_world")]
#[pyfunction]
fn planar_to_world(heading: f64, v: [f64; 2]) -> (f64, f64) {
    let w = vision::planar_to_world(heading, &Vector2::from(v));
    (w.x, w.y)
}

#[doc = pydoc!("ground_point")]
#[pyfunction]
fn ground_point(origin: [f64; 2], heading: f64, distance: f64, bearing_deg: f64) -> (f64, f64) {
    let g = vision::ground_point(&Point2::from(origin), heading, distance, bearing_deg);
    (g.x, g.y)
}

/// Adds the camera's class and functions to `cvq._core`.
pub fn register(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add_class::<PyCamera>()?;
    m.add_function(wrap_pyfunction!(segment_ball, m)?)?;
    m.add_function(wrap_pyfunction!(segment_window, m)?)?;
    m.add_function(wrap_pyfunction!(ball_in_robot_frame, m)?)?;
    m.add_function(wrap_pyfunction!(planar_to_world, m)?)?;
    m.add_function(wrap_pyfunction!(ground_point, m)?)?;
    Ok(())
}
