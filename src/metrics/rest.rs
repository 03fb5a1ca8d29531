//! The per-step metrics besides the core, over any lane type: the gust's maxima before and
//! during it, the named time windows, the step count and the Lyapunov bookkeeping at control
//! samples. [`super::Accumulator`] runs it at `f64`; the batched engine keeps it in SIMD lanes
//! inside [`super::CoreL`]. Every lane's numbers are those of the scalar code: the same maxima
//! and the same sums in the same order (a lane outside a window or without a gust keeps its
//! value by selection, never by adding zero).

use crate::lanes::{Lanes, Mask, pack};
use nalgebra::{SVector, SimdBool, Vector3};

/// `Option<f64>`'s running maximum in lanes: the first value, then the maximum with each
/// later one (`f64::max`, as [`Option::map_or`] with `max` does).
#[derive(Debug, Clone, Copy)]
pub(super) struct MaxL<T: Lanes> {
    /// The maximum so far (meaningless where `n` is 0).
    pub(super) v: T,
    /// How many values it is over.
    pub(super) n: T,
}

impl<T: Lanes> MaxL<T> {
    fn new() -> MaxL<T> {
        MaxL {
            v: T::zero(),
            n: T::zero(),
        }
    }

    /// Adds `x` in the lanes of `m`.
    #[inline(always)]
    fn add(&mut self, m: Mask<T>, x: T) {
        let first = self.n.simd_eq(T::zero());
        let next = x.select(first, self.v.simd_max(x));
        self.v = next.select(m, self.v);
        self.n = (self.n + T::one()).select(m, self.n);
    }

    fn lane(&self, l: usize) -> MaxL<f64> {
        MaxL {
            v: self.v.extract(l),
            n: self.n.extract(l),
        }
    }

    fn pack(f: impl Fn(usize) -> MaxL<f64>) -> MaxL<T> {
        MaxL {
            v: pack(|l| f(l).v),
            n: pack(|l| f(l).n),
        }
    }
}

impl MaxL<f64> {
    /// The maximum, `None` before the first value.
    pub(super) fn get(&self) -> Option<f64> {
        (self.n > 0.0).then_some(self.v)
    }
}

/// One named window's sums in lanes (its name stays with the accumulator).
#[derive(Debug, Clone, Copy)]
pub(super) struct WindowL<T: Lanes> {
    /// `[start, end]` (s); NaN bounds hold no step (a lane with fewer windows than its batch).
    pub(super) start: T,
    pub(super) end: T,
    pub(super) sum_sq: T,
    /// Steps in the window (an exact count below 2⁵³).
    pub(super) n: T,
    pub(super) max_e: T,
    /// The path deviation's maximum (first value, then `max`), with a path only.
    pub(super) max_path: T,
    pub(super) cost_j: T,
    pub(super) max_ang: [T; 3],
}

impl<T: Lanes> WindowL<T> {
    pub(super) fn new(start: f64, end: f64) -> WindowL<T> {
        let z = T::zero();
        WindowL {
            start: T::splat(start),
            end: T::splat(end),
            sum_sq: z,
            n: z,
            max_e: z,
            max_path: z,
            cost_j: z,
            max_ang: [z; 3],
        }
    }

    fn lane(&self, l: usize) -> WindowL<f64> {
        let x = |v: T| v.extract(l);
        WindowL {
            start: x(self.start),
            end: x(self.end),
            sum_sq: x(self.sum_sq),
            n: x(self.n),
            max_e: x(self.max_e),
            max_path: x(self.max_path),
            cost_j: x(self.cost_j),
            max_ang: self.max_ang.map(x),
        }
    }
}

/// The Lyapunov bookkeeping in lanes: the largest `|V|`, the last sample with its reference
/// and wind, and the pairs checked and the increases among them.
#[derive(Debug, Clone, Copy)]
pub(super) struct LyapunovL<T: Lanes> {
    pub(super) tol: T,
    pub(super) max: MaxL<T>,
    /// Whether a previous sample is held (0 or 1).
    pub(super) has_prev: T,
    pub(super) prev_v: T,
    pub(super) prev_ref: SVector<T, 12>,
    pub(super) prev_wind: Vector3<T>,
    /// Exact counts below 2⁵³.
    pub(super) pairs: T,
    pub(super) up: T,
}

impl<T: Lanes> LyapunovL<T> {
    fn new(tol: f64) -> LyapunovL<T> {
        let z = T::zero();
        LyapunovL {
            tol: T::splat(tol),
            max: MaxL::new(),
            has_prev: z,
            prev_v: z,
            prev_ref: SVector::zeros(),
            prev_wind: Vector3::zeros(),
            pairs: z,
            up: z,
        }
    }

    /// Adds the value `v` in the lanes of `m`, with the reference `x_ref` it was computed
    /// for and the wind `wind` then.
    #[inline(always)]
    fn add(&mut self, m: Mask<T>, v: T, x_ref: &SVector<T, 12>, wind: &Vector3<T>) {
        self.max.add(m, v.simd_abs());
        let vmax = self.max.v;
        let mut same = m & self.has_prev.simd_ne(T::zero());
        for i in 0..12 {
            same = same & self.prev_ref[i].simd_eq(x_ref[i]);
        }
        for i in 0..3 {
            same = same & self.prev_wind[i].simd_eq(wind[i]);
        }
        if same.any() {
            // An increase beyond the tolerance, relative to the largest V of the run so far
            // (so round-off near the set-point, where V is tiny, does not count).
            self.pairs = (self.pairs + T::one()).select(same, self.pairs);
            let up = same & v.simd_gt(self.prev_v + self.tol * vmax);
            self.up = (self.up + T::one()).select(up, self.up);
        }
        self.has_prev = T::one().select(m, self.has_prev);
        self.prev_v = v.select(m, self.prev_v);
        for i in 0..12 {
            self.prev_ref[i] = x_ref[i].select(m, self.prev_ref[i]);
        }
        for i in 0..3 {
            self.prev_wind[i] = wind[i].select(m, self.prev_wind[i]);
        }
    }

    fn lane(&self, l: usize) -> LyapunovL<f64> {
        let x = |v: T| v.extract(l);
        LyapunovL {
            tol: x(self.tol),
            max: self.max.lane(l),
            has_prev: x(self.has_prev),
            prev_v: x(self.prev_v),
            prev_ref: self.prev_ref.map(x),
            prev_wind: self.prev_wind.map(x),
            pairs: x(self.pairs),
            up: x(self.up),
        }
    }

    fn pack(f: impl Fn(usize) -> LyapunovL<f64>) -> LyapunovL<T> {
        let p = |g: &dyn Fn(&LyapunovL<f64>) -> f64| pack::<T>(|l| g(&f(l)));
        LyapunovL {
            tol: p(&|c| c.tol),
            max: MaxL::pack(|l| f(l).max),
            has_prev: p(&|c| c.has_prev),
            prev_v: p(&|c| c.prev_v),
            prev_ref: SVector::from_fn(|i, _| p(&|c| c.prev_ref[i])),
            prev_wind: Vector3::from_fn(|i, _| p(&|c| c.prev_wind[i])),
            pairs: p(&|c| c.pairs),
            up: p(&|c| c.up),
        }
    }
}

/// The per-step metrics besides the core and the path deviation and step responses (which
/// stay with each vehicle's [`super::Accumulator`]).
#[derive(Debug, Clone)]
pub(super) struct RestL<T: Lanes> {
    /// Steps added (the lanes share it).
    pub(super) steps: u64,
    /// The gust's `(settle, start, end)`; NaN without a gust (no step is in its windows).
    pub(super) gust: [T; 3],
    pub(super) during: MaxL<T>,
    pub(super) before: MaxL<T>,
    pub(super) windows: Vec<WindowL<T>>,
    pub(super) lyapunov: LyapunovL<T>,
}

impl<T: Lanes> RestL<T> {
    pub(super) fn new(gust: Option<(f64, f64, f64)>) -> RestL<T> {
        let g = gust.map_or([f64::NAN; 3], |(a, b, c)| [a, b, c]);
        RestL {
            steps: 0,
            gust: g.map(T::splat),
            during: MaxL::new(),
            before: MaxL::new(),
            windows: Vec::new(),
            lyapunov: LyapunovL::new(1e-9),
        }
    }

    pub(super) fn set_lyapunov_tolerance(&mut self, tol: f64) {
        self.lyapunov.tol = T::splat(tol);
    }

    /// Adds the step at time `t` (shared by the lanes) with the state `x`, the position error
    /// `e`, the cost increment `dj` and, with a path, the distance `path_d` from it.
    #[inline(always)]
    pub(super) fn step(&mut self, t: f64, x: &SVector<T, 12>, e: T, dj: T, path_d: Option<T>) {
        let tl = T::splat(t);
        let [settle, start, end] = self.gust;
        let during = tl.simd_ge(start) & tl.simd_le(end);
        let before = !during & tl.simd_ge(settle) & tl.simd_lt(start);
        if during.any() {
            self.during.add(during, e);
        }
        if before.any() {
            self.before.add(before, e);
        }
        for w in &mut self.windows {
            let m = tl.simd_ge(w.start) & tl.simd_le(w.end);
            if !m.any() {
                continue;
            }
            w.sum_sq = (w.sum_sq + e * e).select(m, w.sum_sq);
            if let Some(pd) = path_d {
                let first = w.n.simd_eq(T::zero());
                w.max_path = pd
                    .select(first, w.max_path.simd_max(pd))
                    .select(m, w.max_path);
            }
            w.n = (w.n + T::one()).select(m, w.n);
            w.max_e = w.max_e.simd_max(e).select(m, w.max_e);
            w.cost_j = (w.cost_j + dj).select(m, w.cost_j);
            for (i, a) in w.max_ang.iter_mut().enumerate() {
                *a = a.simd_max(x[3 + i].simd_abs()).select(m, *a);
            }
        }
        self.steps += 1;
    }

    /// Adds the Lyapunov values `v` of the lanes of `m` at a control sample, with the
    /// references `x_ref` and the winds `wind` (one per lane).
    #[inline(always)]
    pub(super) fn lyapunov(&mut self, m: Mask<T>, v: T, x_ref: &SVector<T, 12>, wind: &Vector3<T>) {
        if m.any() {
            self.lyapunov.add(m, v, x_ref, wind);
        }
    }

    /// Whether nothing has been added yet.
    pub(super) fn is_fresh(&self) -> bool {
        self.steps == 0 && (0..T::LANES).all(|l| self.lyapunov.has_prev.extract(l) == 0.0)
    }

    pub(super) fn lane(&self, l: usize) -> RestL<f64> {
        RestL {
            steps: self.steps,
            gust: self.gust.map(|v| v.extract(l)),
            during: self.during.lane(l),
            before: self.before.lane(l),
            windows: self.windows.iter().map(|w| w.lane(l)).collect(),
            lyapunov: self.lyapunov.lane(l),
        }
    }

    /// The remainders of up to `T::LANES` vehicles in lanes (lanes past the end repeat the
    /// last): `None` when there are none, too many, or their step counts differ. A lane with
    /// fewer windows than another gets windows that hold no step.
    pub(super) fn pack(rests: &[&RestL<f64>]) -> Option<RestL<T>> {
        let n = rests.len();
        if n == 0 || n > T::LANES || rests.iter().any(|r| r.steps != rests[0].steps) {
            return None;
        }
        let r = |l: usize| rests[l.min(n - 1)];
        let nw = rests.iter().map(|r| r.windows.len()).max().unwrap_or(0);
        let none = WindowL::<f64>::new(f64::NAN, f64::NAN);
        let win = |l: usize, i: usize| *r(l).windows.get(i).unwrap_or(&none);
        Some(RestL {
            steps: rests[0].steps,
            gust: std::array::from_fn(|i| pack(|l| r(l).gust[i])),
            during: MaxL::pack(|l| r(l).during),
            before: MaxL::pack(|l| r(l).before),
            windows: (0..nw)
                .map(|i| {
                    let p = |g: &dyn Fn(&WindowL<f64>) -> f64| pack::<T>(|l| g(&win(l, i)));
                    WindowL {
                        start: p(&|w| w.start),
                        end: p(&|w| w.end),
                        sum_sq: p(&|w| w.sum_sq),
                        n: p(&|w| w.n),
                        max_e: p(&|w| w.max_e),
                        max_path: p(&|w| w.max_path),
                        cost_j: p(&|w| w.cost_j),
                        max_ang: std::array::from_fn(|k| p(&|w| w.max_ang[k])),
                    }
                })
                .collect(),
            lyapunov: LyapunovL::pack(|l| r(l).lyapunov),
        })
    }
}
