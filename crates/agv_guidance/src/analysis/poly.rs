//! Small real polynomials, complex numbers and rational transfer functions:
//! just enough algebra for the chapter 7 analysis (degrees ≤ 4).
//!
//! Invariants: a [`Poly`] stores its coefficients in *ascending* powers
//! (`c[0] + c[1] x + …`) with no trailing (leading-power) zeros, so
//! `degree()` is exact; the zero polynomial has an empty coefficient list.

use super::AnalysisError;

/// A complex number (only what root finding and pole reporting need).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Complex {
    pub re: f64,
    pub im: f64,
}

impl Complex {
    pub const fn new(re: f64, im: f64) -> Self {
        Self { re, im }
    }

    pub const fn real(re: f64) -> Self {
        Self { re, im: 0.0 }
    }

    pub fn abs(self) -> f64 {
        self.re.hypot(self.im)
    }

    fn add(self, o: Self) -> Self {
        Self::new(self.re + o.re, self.im + o.im)
    }

    fn sub(self, o: Self) -> Self {
        Self::new(self.re - o.re, self.im - o.im)
    }

    fn mul(self, o: Self) -> Self {
        Self::new(self.re * o.re - self.im * o.im, self.re * o.im + self.im * o.re)
    }

    fn div(self, o: Self) -> Self {
        let d = o.re * o.re + o.im * o.im;
        Self::new((self.re * o.re + self.im * o.im) / d, (self.im * o.re - self.re * o.im) / d)
    }
}

/// A real polynomial, coefficients in ascending powers.
#[derive(Debug, Clone, PartialEq)]
pub struct Poly {
    coeffs: Vec<f64>,
}

impl Poly {
    /// From ascending coefficients (`[c0, c1, …]`); leading zeros are trimmed.
    pub fn new(ascending: Vec<f64>) -> Self {
        let mut coeffs = ascending;
        while coeffs.last() == Some(&0.0) {
            coeffs.pop();
        }
        Self { coeffs }
    }

    /// The monic polynomial `Π (x − r)` with the given real roots.
    pub fn from_real_roots(roots: &[f64]) -> Self {
        roots.iter().fold(Self::new(vec![1.0]), |p, &r| p.mul(&Self::new(vec![-r, 1.0])))
    }

    /// Ascending coefficients.
    pub fn coeffs(&self) -> &[f64] {
        &self.coeffs
    }

    /// Degree (0 for constants and for the zero polynomial).
    pub fn degree(&self) -> usize {
        self.coeffs.len().saturating_sub(1)
    }

    /// Coefficient of `x^power` (0 beyond the degree).
    pub fn coeff(&self, power: usize) -> f64 {
        self.coeffs.get(power).copied().unwrap_or(0.0)
    }

    pub fn eval(&self, x: f64) -> f64 {
        self.coeffs.iter().rev().fold(0.0, |acc, &c| acc * x + c)
    }

    pub fn eval_complex(&self, z: Complex) -> Complex {
        self.coeffs
            .iter()
            .rev()
            .fold(Complex::real(0.0), |acc, &c| acc.mul(z).add(Complex::real(c)))
    }

    pub fn derivative(&self) -> Self {
        Self::new(self.coeffs.iter().enumerate().skip(1).map(|(i, &c)| c * i as f64).collect())
    }

    pub fn scale(&self, k: f64) -> Self {
        Self::new(self.coeffs.iter().map(|c| c * k).collect())
    }

    pub fn add(&self, other: &Self) -> Self {
        let n = self.coeffs.len().max(other.coeffs.len());
        Self::new((0..n).map(|i| self.coeff(i) + other.coeff(i)).collect())
    }

    pub fn sub(&self, other: &Self) -> Self {
        self.add(&other.scale(-1.0))
    }

    pub fn mul(&self, other: &Self) -> Self {
        if self.coeffs.is_empty() || other.coeffs.is_empty() {
            return Self::new(Vec::new());
        }
        let mut out = vec![0.0; self.coeffs.len() + other.coeffs.len() - 1];
        for (i, a) in self.coeffs.iter().enumerate() {
            for (o, b) in out.iter_mut().skip(i).zip(&other.coeffs) {
                *o += a * b;
            }
        }
        Self::new(out)
    }

    /// `self^n`.
    pub fn pow(&self, n: usize) -> Self {
        (0..n).fold(Self::new(vec![1.0]), |p, _| p.mul(self))
    }

    /// All complex roots. Degrees 1 and 2 in closed form; higher degrees by
    /// Durand–Kerner iteration (a repeated root is then accurate to about
    /// √ε relative, ample for pole reporting).
    pub fn roots(&self) -> Result<Vec<Complex>, AnalysisError> {
        if self.coeffs.iter().any(|c| !c.is_finite()) {
            return Err(AnalysisError::NonFinite("polynomial coefficient"));
        }
        let lead = self.coeff(self.degree());
        match self.degree() {
            0 => Ok(Vec::new()),
            1 => Ok(vec![Complex::real(-self.coeff(0) / lead)]),
            2 => Ok(quadratic_roots(lead, self.coeff(1), self.coeff(0)).to_vec()),
            n => self.durand_kerner(n, lead),
        }
    }

    fn durand_kerner(&self, n: usize, lead: f64) -> Result<Vec<Complex>, AnalysisError> {
        let monic = self.scale(1.0 / lead);
        let radius = 1.0 + monic.coeffs.iter().take(n).fold(0.0_f64, |m, c| m.max(c.abs()));
        let seed = Complex::new(0.4, 0.9);
        let mut z: Vec<Complex> = (0..n)
            .map(|k| {
                let mut p = Complex::real(radius);
                for _ in 0..k {
                    p = p.mul(seed);
                }
                p
            })
            .collect();
        for _ in 0..2000 {
            let mut largest_step = 0.0_f64;
            for i in 0..z.len() {
                let zi = z.get(i).copied().unwrap_or(Complex::real(0.0));
                let mut denom = Complex::real(1.0);
                for (j, zj) in z.iter().enumerate() {
                    if j != i {
                        denom = denom.mul(zi.sub(*zj));
                    }
                }
                let step = monic.eval_complex(zi).div(denom);
                if let Some(slot) = z.get_mut(i) {
                    *slot = zi.sub(step);
                }
                largest_step = largest_step.max(step.abs() / (1.0 + zi.abs()));
            }
            if largest_step < 1e-15 {
                break;
            }
        }
        if z.iter().any(|r| !r.re.is_finite() || !r.im.is_finite()) {
            return Err(AnalysisError::NoConvergence("polynomial roots"));
        }
        Ok(z)
    }
}

/// Roots of `a x² + b x + c` (a ≠ 0), real pair or complex-conjugate pair,
/// the first with the larger real part (or positive imaginary part).
pub fn quadratic_roots(a: f64, b: f64, c: f64) -> [Complex; 2] {
    let disc = b * b - 4.0 * a * c;
    if disc >= 0.0 {
        // Numerically stable form (no cancellation).
        let q = -0.5 * (b + b.signum() * disc.sqrt());
        let (r1, r2) = if q == 0.0 { (0.0, 0.0) } else { (q / a, c / q) };
        let (hi, lo) = if r1 >= r2 { (r1, r2) } else { (r2, r1) };
        [Complex::real(hi), Complex::real(lo)]
    } else {
        let re = -b / (2.0 * a);
        let im = (-disc).sqrt() / (2.0 * a).abs();
        [Complex::new(re, im), Complex::new(re, -im)]
    }
}

/// A rational transfer function `num(x) / den(x)` in `s`, `z` or `w`.
#[derive(Debug, Clone, PartialEq)]
pub struct Rational {
    pub num: Poly,
    pub den: Poly,
}

impl Rational {
    pub fn new(num: Poly, den: Poly) -> Self {
        Self { num, den }
    }

    /// Series connection `self · other`.
    pub fn series(&self, other: &Self) -> Self {
        Self::new(self.num.mul(&other.num), self.den.mul(&other.den))
    }

    /// `gain · self`.
    pub fn scale(&self, gain: f64) -> Self {
        Self::new(self.num.scale(gain), self.den.clone())
    }

    /// Closed-loop characteristic polynomial `den + gain · num` of unity
    /// feedback round `gain · self`.
    pub fn characteristic(&self, gain: f64) -> Poly {
        self.den.add(&self.num.scale(gain))
    }

    pub fn eval(&self, x: f64) -> f64 {
        self.num.eval(x) / self.den.eval(x)
    }
}
