//! Batch calls: eval, sample or pdf for many rows (directions, optionally one shading point
//! each) of one material, spread over worker threads.
//!
//! - The material and the call's arguments are checked once; a failure there fails the call
//!   and writes nothing.
//! - Row `i` is the single call (`api::eval`, `sample`, `pdf`) at its own point and directions
//!   with the seed `row_seed(seed, i)`, so its result is bit-identical to that call, whatever
//!   the thread count and however rows are split between threads.
//! - A row whose own input is bad (a direction; a texel at its point) gets the status the
//!   single call would return and zeros as output; the other rows are still computed. The
//!   call returns the status of the lowest failed row and names it.
//! - Without a texture callback no parameter can vary between rows, so the stack is resolved
//!   once per call instead of once per row. Nothing is allocated per row.

use rayon::prelude::*;

use crate::api;
use crate::descriptor::*;
use crate::estimator;
use crate::pool;
use crate::rng::{mix64, Sampler};
use crate::stack::{self, Reduce, Stack};
use crate::status::{Error, LayeredStatus};
use crate::validate::Valid;

/// The seed of row `row` of a batch call made with `seed`: `layered_eval_ex` (etc.) with this
/// seed gives that row's result. Rows of calls with different seeds are independent streams
/// (nearby seeds are mixed first), unlike `seed + row`.
#[inline]
pub fn row_seed(seed: u64, row: usize) -> u64 {
    mix64(seed).wrapping_add(row as u64)
}

/// Why a batch call failed.
#[derive(Clone, Debug, PartialEq)]
pub enum BatchError {
    /// The call itself (an argument, the material): nothing was written.
    Call(Error),
    /// One or more rows failed; every row was written (zeros where it failed), and `row` is
    /// the lowest of them. `field` names the bad direction (`wi`/`wo`) when that was the cause.
    Row {
        row: usize,
        status: LayeredStatus,
        field: Option<&'static str>,
    },
}

impl BatchError {
    pub fn status(&self) -> LayeredStatus {
        match self {
            BatchError::Call(e) => e.status,
            BatchError::Row { status, .. } => *status,
        }
    }

    /// The error with its place: a failed row is named in the message.
    pub fn to_error(&self) -> Error {
        match self {
            BatchError::Call(e) => e.clone(),
            BatchError::Row { row, status, field } => Error::new(
                *status,
                -1,
                *field,
                format!("row {row}: {}", status.as_str()),
            ),
        }
    }
}

/// What the rows of one call share.
#[derive(Clone, Copy, Debug)]
pub struct Batch<'a> {
    pub material: &'a LayeredMaterial,
    /// One shading point per row, or None: every row at the all-zero point.
    pub points: Option<&'a [LayeredShadingPoint]>,
    pub seed: u64,
    /// Worker threads: 0 every core, 1 the calling thread only (see `pool`).
    pub threads: u32,
}

fn call_error(status: LayeredStatus, field: &'static str, message: &str) -> BatchError {
    BatchError::Call(Error::new(status, -1, Some(field), message.to_string()))
}

fn check_len(len: usize, n: usize, field: &'static str) -> Result<(), BatchError> {
    if len == n {
        Ok(())
    } else {
        Err(call_error(
            LayeredStatus::InvalidArgument,
            field,
            &format!("{field} has {len} rows, expected {n}"),
        ))
    }
}

/// An output array written by many threads, each row by exactly one of them (or no array).
struct Sink<T>(*mut T);

// SAFETY: rows are disjoint; each index is written once, by the thread that owns its row.
unsafe impl<T: Send> Send for Sink<T> {}
unsafe impl<T: Send> Sync for Sink<T> {}

impl<T> Sink<T> {
    fn new(s: Option<&mut [T]>) -> Self {
        Sink(s.map_or(std::ptr::null_mut(), |s| s.as_mut_ptr()))
    }

    /// # Safety
    /// `i` is in bounds and written by no one else.
    #[inline]
    unsafe fn put(&self, i: usize, v: T) {
        if !self.0.is_null() {
            self.0.add(i).write(v);
        }
    }
}

impl<'a> Batch<'a> {
    /// Checks what all rows share: the point array's length, then the material.
    fn check(&self, n: usize) -> Result<Valid<'a>, BatchError> {
        if let Some(p) = self.points {
            check_len(p.len(), n, "points")?;
        }
        // The message is built only on failure: the no-allocation path stays clean.
        Valid::status(self.material).map_err(|s| {
            let e = Valid::check(self.material).err();
            BatchError::Call(e.unwrap_or_else(|| Error::new(s, -1, None, s.as_str().into())))
        })
    }

    /// The stack all rows share, when no texture can make them differ: texture ids require a
    /// callback (validation), and the point is only ever passed to the callback.
    fn shared(&self, valid: Valid<'a>) -> Result<Option<Stack>, BatchError> {
        if self.material.texture_fn.is_some() {
            return Ok(None);
        }
        let mut s = Stack::new();
        stack::resolve_valid_into(
            valid,
            &LayeredShadingPoint::default(),
            Reduce::All,
            &mut |_| {},
            &mut s,
        )
        .map_err(|st| call_error(st, "layers", st.as_str()))?;
        Ok(Some(s))
    }

    /// Runs `row(i, stack)` for every row, where `stack` is `shared` or else the material
    /// resolved at row i's point (or why that failed), and returns the lowest failed row.
    /// `row` writes its outputs, zeros on failure; it checks the directions before the stack,
    /// as the single calls do.
    fn run(
        &self,
        valid: Valid<'a>,
        shared: Option<&Stack>,
        n: usize,
        status: Option<&mut [u32]>,
        row: impl Fn(usize, Result<&Stack, LayeredStatus>) -> Result<(), LayeredStatus> + Sync,
    ) -> Option<(usize, LayeredStatus)> {
        let zero = LayeredShadingPoint::default();
        let status = Sink::new(status);
        // A single row gains nothing from waking a pool.
        let threads = if n > 1 { pool::get(self.threads) } else { None };
        let workers = threads.as_ref().map_or(1, |p| p.current_num_threads());
        // Rows per task: several tasks per thread for balance, few enough to keep the
        // scheduling cost far below the rows' own.
        let chunk = (n / (8 * workers)).clamp(1, 64);
        let chunks = n.div_ceil(chunk);
        let do_chunk = |c: usize| -> Option<(usize, LayeredStatus)> {
            let mut local = Stack::new();
            let mut first = None;
            for i in c * chunk..((c + 1) * chunk).min(n) {
                let st = match shared {
                    Some(s) => row(i, Ok(s)),
                    None => {
                        let p = self.points.map_or(&zero, |p| &p[i]);
                        let r = stack::resolve_valid_into(
                            valid,
                            p,
                            Reduce::All,
                            &mut |_| {},
                            &mut local,
                        );
                        row(i, r.map(|()| &local))
                    }
                };
                let st = st.err().unwrap_or(LayeredStatus::Ok);
                // SAFETY: row i belongs to this chunk only.
                unsafe { status.put(i, st as u32) };
                if st != LayeredStatus::Ok && first.is_none() {
                    first = Some((i, st));
                }
            }
            first
        };
        let lowest =
            |a: Option<(usize, LayeredStatus)>, b: Option<(usize, LayeredStatus)>| match (a, b) {
                (Some(x), Some(y)) => Some(if x.0 <= y.0 { x } else { y }),
                (x, y) => x.or(y),
            };
        match threads {
            None => (0..chunks).map(do_chunk).fold(None, lowest),
            Some(p) => p.install(|| {
                (0..chunks)
                    .into_par_iter()
                    .map(do_chunk)
                    .reduce(|| None, lowest)
            }),
        }
    }

    /// The rows' failure as a `BatchError`, naming the bad direction when there is one.
    fn failed(
        first: Option<(usize, LayeredStatus)>,
        wi: &[[f32; 3]],
        wo: Option<&[[f32; 3]]>,
    ) -> Result<(), BatchError> {
        let Some((row, status)) = first else {
            return Ok(());
        };
        let field = if status != LayeredStatus::InvalidDirection {
            None
        } else if api::direction(wi[row]).is_err() {
            Some("wi")
        } else {
            wo.map(|_| "wo")
        };
        Err(BatchError::Row { row, status, field })
    }

    /// `api::eval` for every row: `out[i]` is f(wi[i], wo[i]) over `samples` paths, `stats[i]`
    /// its statistics, `status[i]` its status (each optional array has one entry per row).
    pub fn eval(
        &self,
        wi: &[[f32; 3]],
        wo: &[[f32; 3]],
        samples: u32,
        out: &mut [[f32; 3]],
        stats: Option<&mut [LayeredEvalStats]>,
        status: Option<&mut [u32]>,
    ) -> Result<(), BatchError> {
        let n = out.len();
        check_len(wi.len(), n, "wi")?;
        check_len(wo.len(), n, "wo")?;
        if let Some(s) = &stats {
            check_len(s.len(), n, "stats")?;
        }
        if let Some(s) = &status {
            check_len(s.len(), n, "row_status")?;
        }
        if samples == 0 {
            return Err(call_error(
                LayeredStatus::InvalidArgument,
                "samples",
                "samples is 0",
            ));
        }
        let valid = self.check(n)?;
        let shared = self.shared(valid)?;
        if let Some(s) = &shared {
            // The same for every row: the call's failure, not each row's.
            estimator::supports(s).map_err(BatchError::Call)?;
        }
        let (f, st) = (Sink::new(Some(out)), Sink::new(stats));
        let base = mix64(self.seed);
        let first = self.run(valid, shared.as_ref(), n, status, |i, stack| {
            let r = api::direction(wi[i]).and_then(|a| {
                let b = api::direction(wo[i])?;
                let seed = base.wrapping_add(i as u64);
                api::eval_resolved(self.material, stack?, a, b, seed, samples)
            });
            let (v, s) = r.unwrap_or_default();
            // SAFETY: row i is written by this call of the closure only.
            unsafe {
                f.put(i, v);
                st.put(i, s);
            }
            r.map(|_| ())
        });
        Self::failed(first, wi, Some(wo))
    }

    /// `api::sample` for every row: `out[i]` samples from `wi[i]`; a failed row gets no sample.
    pub fn sample(
        &self,
        wi: &[[f32; 3]],
        out: &mut [LayeredSample],
        status: Option<&mut [u32]>,
    ) -> Result<(), BatchError> {
        let n = out.len();
        check_len(wi.len(), n, "wi")?;
        if let Some(s) = &status {
            check_len(s.len(), n, "row_status")?;
        }
        let valid = self.check(n)?;
        let shared = self.shared(valid)?;
        let o = Sink::new(Some(out));
        let base = mix64(self.seed);
        let first = self.run(valid, shared.as_ref(), n, status, |i, stack| {
            let r = api::direction(wi[i]).and_then(|a| {
                api::sample_resolved(
                    self.material,
                    stack?,
                    a,
                    Sampler::new(base.wrapping_add(i as u64)),
                )
            });
            // SAFETY: as in `eval`.
            unsafe { o.put(i, r.unwrap_or_default()) };
            r.map(|_| ())
        });
        Self::failed(first, wi, None)
    }

    /// `api::pdf` for every row (the seed is passed on as the single call takes it).
    pub fn pdf(
        &self,
        wi: &[[f32; 3]],
        wo: &[[f32; 3]],
        out: &mut [f32],
        status: Option<&mut [u32]>,
    ) -> Result<(), BatchError> {
        let n = out.len();
        check_len(wi.len(), n, "wi")?;
        check_len(wo.len(), n, "wo")?;
        if let Some(s) = &status {
            check_len(s.len(), n, "row_status")?;
        }
        let valid = self.check(n)?;
        let shared = self.shared(valid)?;
        let o = Sink::new(Some(out));
        let first = self.run(valid, shared.as_ref(), n, status, |i, stack| {
            let r = api::direction(wi[i]).and_then(|a| {
                let b = api::direction(wo[i])?;
                Ok(api::pdf_resolved(self.material, stack?, a, b))
            });
            // SAFETY: as in `eval`.
            unsafe { o.put(i, r.unwrap_or(0.0)) };
            r.map(|_| ())
        });
        Self::failed(first, wi, Some(wo))
    }
}
