//! NIST StRD nonlinear regression problems: the `.dat` parser, the 27 models with exact
//! derivatives (forward-mode dual numbers), and a driver that solves one problem from one
//! start with rigcal's Levenberg–Marquardt and scores it by the log relative error (LRE).
//!
//! Test-only: shared by `tests/nist.rs` and `examples/nist.rs` (`#[path]` include).
#![allow(dead_code, clippy::needless_range_loop)]

use std::ops::{Add, Div, Mul, Neg, Sub};
use std::path::Path;

use nalgebra::{DMatrix, DVector};
use rigcal::graph::{Factor, FactorError, Key, Loss, NoiseModel, Problem, Values};
use rigcal::solve::{LinearSolverKind, SolverOptions, Summary, solve};

/// Most parameters of any NIST problem (ENSO has 9).
const N: usize = 9;

/// A forward-mode dual number with up to 9 partial derivatives.
#[derive(Clone, Copy, Debug)]
pub struct D {
    v: f64,
    d: [f64; N],
}

impl D {
    fn c(v: f64) -> D {
        D { v, d: [0.0; N] }
    }
    fn var(v: f64, i: usize) -> D {
        let mut d = [0.0; N];
        d[i] = 1.0;
        D { v, d }
    }
    fn map(self, f: f64, df: f64) -> D {
        let mut d = self.d;
        d.iter_mut().for_each(|x| *x *= df);
        D { v: f, d }
    }
    fn exp(self) -> D {
        let e = self.v.exp();
        self.map(e, e)
    }
    fn ln(self) -> D {
        self.map(self.v.ln(), 1.0 / self.v)
    }
    fn powf(self, p: f64) -> D {
        self.map(self.v.powf(p), p * self.v.powf(p - 1.0))
    }
    fn powd(self, p: D) -> D {
        (self.ln() * p).exp()
    }
    fn sin(self) -> D {
        self.map(self.v.sin(), self.v.cos())
    }
    fn cos(self) -> D {
        self.map(self.v.cos(), -self.v.sin())
    }
    fn atan(self) -> D {
        self.map(self.v.atan(), 1.0 / (1.0 + self.v * self.v))
    }
    fn sq(self) -> D {
        self * self
    }
}

impl Add for D {
    type Output = D;
    fn add(self, o: D) -> D {
        let mut d = self.d;
        d.iter_mut().zip(o.d).for_each(|(a, b)| *a += b);
        D { v: self.v + o.v, d }
    }
}
impl Sub for D {
    type Output = D;
    fn sub(self, o: D) -> D {
        self + (-o)
    }
}
impl Neg for D {
    type Output = D;
    fn neg(self) -> D {
        self.map(-self.v, -1.0)
    }
}
impl Mul for D {
    type Output = D;
    fn mul(self, o: D) -> D {
        let mut d = [0.0; N];
        for i in 0..N {
            d[i] = self.d[i] * o.v + self.v * o.d[i];
        }
        D { v: self.v * o.v, d }
    }
}
impl Div for D {
    type Output = D;
    fn div(self, o: D) -> D {
        let mut d = [0.0; N];
        let inv = 1.0 / o.v;
        for i in 0..N {
            d[i] = (self.d[i] * o.v - self.v * o.d[i]) * inv * inv;
        }
        D { v: self.v * inv, d }
    }
}
impl Add<f64> for D {
    type Output = D;
    fn add(self, o: f64) -> D {
        D {
            v: self.v + o,
            d: self.d,
        }
    }
}
impl Mul<f64> for D {
    type Output = D;
    fn mul(self, o: f64) -> D {
        self.map(self.v * o, o)
    }
}
impl Add<D> for f64 {
    type Output = D;
    fn add(self, o: D) -> D {
        o + self
    }
}
impl Sub<D> for f64 {
    type Output = D;
    fn sub(self, o: D) -> D {
        -o + self
    }
}
impl Mul<D> for f64 {
    type Output = D;
    fn mul(self, o: D) -> D {
        o * self
    }
}
impl Div<D> for f64 {
    type Output = D;
    fn div(self, o: D) -> D {
        D::c(self) / o
    }
}

/// A model `y = f(x; b)`; `x` holds the predictors of one observation.
pub type Model = fn(&[f64], &[D]) -> D;

/// The model of a NIST problem, by dataset name, as written in its `.dat` file.
pub fn model(name: &str) -> Option<Model> {
    use std::f64::consts::PI;
    let m: Model = match name {
        "Misra1a" | "BoxBOD" => |x, b| b[0] * (1.0 - (-(b[1] * x[0])).exp()),
        "Misra1b" => |x, b| b[0] * (1.0 - (1.0 + b[1] * (x[0] / 2.0)).powf(-2.0)),
        "Misra1c" => |x, b| b[0] * (1.0 - (1.0 + 2.0 * b[1] * x[0]).powf(-0.5)),
        "Misra1d" => |x, b| b[0] * b[1] * x[0] / (1.0 + b[1] * x[0]),
        "Chwirut1" | "Chwirut2" => |x, b| (-(b[0] * x[0])).exp() / (b[1] + b[2] * x[0]),
        "Lanczos1" | "Lanczos2" | "Lanczos3" => |x, b| {
            b[0] * (-(b[1] * x[0])).exp()
                + b[2] * (-(b[3] * x[0])).exp()
                + b[4] * (-(b[5] * x[0])).exp()
        },
        "Gauss1" | "Gauss2" | "Gauss3" => |x, b| {
            b[0] * (-(b[1] * x[0])).exp()
                + b[2] * (-((x[0] - b[3]).sq() / b[4].sq())).exp()
                + b[5] * (-((x[0] - b[6]).sq() / b[7].sq())).exp()
        },
        "DanWood" => |x, b| b[0] * D::c(x[0]).powd(b[1]),
        "Kirby2" => |x, b| {
            (b[0] + b[1] * x[0] + b[2] * (x[0] * x[0])) / (1.0 + b[3] * x[0] + b[4] * (x[0] * x[0]))
        },
        "Hahn1" | "Thurber" => |x, b| {
            let (x1, x2, x3) = (x[0], x[0] * x[0], x[0] * x[0] * x[0]);
            (b[0] + b[1] * x1 + b[2] * x2 + b[3] * x3) / (1.0 + b[4] * x1 + b[5] * x2 + b[6] * x3)
        },
        "Nelson" => |x, b| b[0] - b[1] * x[0] * (-(b[2] * x[1])).exp(),
        "MGH17" => |x, b| b[0] + b[1] * (-(b[3] * x[0])).exp() + b[2] * (-(b[4] * x[0])).exp(),
        "Rat42" => |x, b| b[0] / (1.0 + (b[1] - b[2] * x[0]).exp()),
        "MGH09" => |x, b| b[0] * (x[0] * x[0] + b[1] * x[0]) / (x[0] * x[0] + b[2] * x[0] + b[3]),
        "MGH10" => |x, b| b[0] * (b[1] / (b[2] + x[0])).exp(),
        "Eckerle4" => |x, b| (b[0] / b[1]) * (-0.5 * ((x[0] - b[2]) / b[1]).sq()).exp(),
        "Rat43" => |x, b| b[0] / (1.0 + (b[1] - b[2] * x[0]).exp()).powd(1.0 / b[3]),
        "Bennett5" => |x, b| b[0] * (b[1] + x[0]).powd(-1.0 / b[2]),
        "ENSO" => |x, b| {
            let t = 2.0 * PI * x[0];
            b[0] + b[1] * (t / 12.0).cos()
                + b[2] * (t / 12.0).sin()
                + b[4] * (t / b[3]).cos()
                + b[5] * (t / b[3]).sin()
                + b[7] * (t / b[6]).cos()
                + b[8] * (t / b[6]).sin()
        },
        "Roszman1" => |x, b| b[0] - b[1] * x[0] - (b[2] / (x[0] - b[3])).atan() * (1.0 / PI),
        _ => return None,
    };
    Some(m)
}

impl Div<f64> for D {
    type Output = D;
    fn div(self, o: f64) -> D {
        self * (1.0 / o)
    }
}

/// One NIST dataset.
#[derive(Debug, Clone)]
pub struct Dataset {
    pub name: String,
    /// `starts[k][i]`: parameter `i` of start `k` (two starts).
    pub starts: [Vec<f64>; 2],
    pub certified: Vec<f64>,
    /// One row per observation: `[y, x1, (x2)]`.
    pub rows: Vec<Vec<f64>>,
}

/// Parses a NIST StRD `.dat` file.
pub fn parse(path: &Path) -> Result<Dataset, String> {
    let text = std::fs::read_to_string(path).map_err(|e| format!("{}: {e}", path.display()))?;
    let name = path
        .file_stem()
        .and_then(|s| s.to_str())
        .ok_or_else(|| format!("{}: no file name", path.display()))?
        .to_string();
    let mut starts = [Vec::new(), Vec::new()];
    let mut certified = Vec::new();
    let mut rows = Vec::new();
    let mut in_data = false;
    for (ln, line) in text.lines().enumerate() {
        let t = line.trim();
        if in_data {
            if t.is_empty() {
                continue;
            }
            let row: Result<Vec<f64>, _> = t.split_whitespace().map(str::parse).collect();
            rows.push(
                row.map_err(|e| format!("{}:{}: bad data row: {e}", path.display(), ln + 1))?,
            );
            continue;
        }
        if t.starts_with('b') && t.contains('=') {
            let (lhs, rhs) = t.split_once('=').expect("checked contains('=')");
            if lhs.trim()[1..].parse::<usize>().is_ok() {
                let v: Result<Vec<f64>, _> = rhs.split_whitespace().map(str::parse).collect();
                let v = v.map_err(|e| {
                    format!("{}:{}: bad parameter line: {e}", path.display(), ln + 1)
                })?;
                if v.len() != 4 {
                    return Err(format!(
                        "{}:{}: expected 4 numbers (start 1, start 2, certified, sd), got {}",
                        path.display(),
                        ln + 1,
                        v.len()
                    ));
                }
                starts[0].push(v[0]);
                starts[1].push(v[1]);
                certified.push(v[2]);
            }
        }
        // The data header names the columns ("Data:   y   x"), unlike the description block.
        if let Some(rest) = t.strip_prefix("Data:")
            && rest.split_whitespace().next() == Some("y")
        {
            in_data = true;
        }
    }
    if certified.is_empty() || rows.is_empty() {
        return Err(format!(
            "{}: no parameters or no data found",
            path.display()
        ));
    }
    Ok(Dataset {
        name,
        starts,
        certified,
        rows,
    })
}

/// `r = y − f(x; b)` for one observation (`log y` for Nelson, as its model is written).
struct Observation {
    keys: [Key; 1],
    model: Model,
    x: Vec<f64>,
    y: f64,
}

impl Factor for Observation {
    fn keys(&self) -> &[Key] {
        &self.keys
    }
    fn residual_dim(&self) -> usize {
        1
    }
    fn evaluate(
        &self,
        values: &Values,
        residual: &mut [f64],
        jacobians: Option<&mut [DMatrix<f64>]>,
    ) -> Result<(), FactorError> {
        let b: &DVector<f64> = values.get(&self.keys[0])?;
        let bd: Vec<D> = b.iter().enumerate().map(|(i, &v)| D::var(v, i)).collect();
        let f = (self.model)(&self.x, &bd);
        residual[0] = self.y - f.v;
        if let Some(j) = jacobians {
            for i in 0..b.len() {
                j[0][(0, i)] = -f.d[i];
            }
        }
        Ok(())
    }
    fn kind(&self) -> &'static str {
        "nist observation"
    }
}

/// Options for NIST, as Ceres' `nist.cc` sets them: every tolerance at machine epsilon and up
/// to 10 000 iterations (the problems are built to be hard), with the given linear solver.
pub fn nist_options_with(linear_solver: LinearSolverKind) -> SolverOptions {
    SolverOptions {
        linear_solver,
        max_iterations: 10000,
        function_tolerance: f64::EPSILON,
        parameter_tolerance: f64::EPSILON,
        gradient_tolerance: f64::EPSILON,
        ..SolverOptions::default()
    }
}

/// [`nist_options_with`] with a dense QR of the Jacobian (Ceres' `nist.cc` default).
pub fn nist_options() -> SolverOptions {
    nist_options_with(LinearSolverKind::DenseQr)
}

/// Log relative error of `x` against certified `c`, clamped to `[0, 11]`.
pub fn lre(x: f64, c: f64) -> f64 {
    let rel = ((x - c) / c).abs();
    if rel == 0.0 {
        11.0
    } else if !rel.is_finite() {
        0.0
    } else {
        (-rel.log10()).clamp(0.0, 11.0)
    }
}

/// Solves `data` from start `start` (0 or 1); returns the minimum LRE over parameters, the
/// estimate and the solver summary.
pub fn solve_dataset(
    data: &Dataset,
    start: usize,
    options: &SolverOptions,
) -> Result<(f64, Vec<f64>, Summary), String> {
    let model = model(&data.name).ok_or_else(|| format!("no model for {}", data.name))?;
    let key = Key::param("b");
    let mut problem = Problem::new();
    problem.insert(key.clone(), DVector::from_vec(data.starts[start].clone()));
    for row in &data.rows {
        let y = if data.name == "Nelson" {
            row[0].ln()
        } else {
            row[0]
        };
        let obs = Observation {
            keys: [key.clone()],
            model,
            x: row[1..].to_vec(),
            y,
        };
        problem
            .add_factor(Box::new(obs), NoiseModel::Unit, Loss::Trivial)
            .map_err(|e| e.to_string())?;
    }
    let summary = solve(&mut problem, options).map_err(|e| e.to_string())?;
    let b: &DVector<f64> = problem.values().get(&key).map_err(|e| e.to_string())?;
    let min_lre = b
        .iter()
        .zip(&data.certified)
        .map(|(x, c)| lre(*x, *c))
        .fold(f64::INFINITY, f64::min);
    Ok((min_lre, b.as_slice().to_vec(), summary))
}
