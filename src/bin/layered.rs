//! `layered`: evaluate, sample and give the PDF of a layered material from a JSON file.
//!
//! It calls the library through its C functions (`layered_material_from_json`,
//! `layered_eval_ex`, `layered_sample`, `layered_pdf`), so that it exercises the ABI a
//! renderer links against. Exit status: 0 on success, 2 for bad arguments or a bad material
//! file, 1 when the library reports a failure while shading.

use std::ffi::{c_char, CStr, CString};
use std::io::Write;
use std::process::ExitCode;
use std::time::Instant;

use layered::ffi;
use layered::{
    LayeredError, LayeredEvalStats, LayeredMaterial, LayeredSample, LayeredStatus,
    LAYERED_SAMPLE_CAP_HIT, LAYERED_SAMPLE_REFLECTION, LAYERED_SAMPLE_TRANSMISSION,
};
use serde_json::{json, Value};

const SYNOPSIS: &str = "\
usage:
  layered eval   MATERIAL.json --wi X,Y,Z --wo X,Y,Z [--samples N] [--seed S] [--name NAME] [--json]
  layered albedo MATERIAL.json --wi X,Y,Z             [--samples N] [--seed S] [--name NAME] [--json]
  layered pdf    MATERIAL.json --wi X,Y,Z --wo X,Y,Z [--samples N] [--seed S] [--name NAME] [--json]
  layered describe MATERIAL.json [--name NAME]
  (every command also takes --texel ID=X,Y,Z[,W], repeatable)
  layered --help | --version";

const DETAILS: &str = "\
  eval     the BSDF value f(wi, wo), RGB, WITHOUT the cosine factor: the mean of N Monte Carlo
           paths (one layered_eval_ex call), with its standard error
  albedo   the directional albedo from wi: the mean of N layered_sample weights (f*|cos|/p,
           seeds S, S+1, ...), split into reflection (wo on the side of wi) and transmission
  pdf      layered_pdf(wi, wo), the sampling density for MIS (per steradian), averaged over N
           calls with seeds S, S+1, ...
  describe the stack as resolved: interfaces with their IORs above and below, gaps and their
           media, and what the exact reductions removed or merged

  Directions are in the local shading frame (z = normal), both pointing away from the surface;
  they need not be normalised. --texel ID=X,Y,Z[,W] answers texture id ID with that constant
  texel (normal maps: the tangent-space normal; scalars: X; one number V means V,V,V), so
  materials that name textures can be tried without a host. --name reads materials[NAME] from a library document
  {\"materials\": {...}}. --json prints one JSON object. Defaults: --samples 16384 (eval),
  100000 (albedo), 1 (pdf); --seed 0. ns_per_call is the wall time divided by the number of
  samples (eval: paths of one layered_eval_ex call).

  Exit status: 0 success, 2 bad arguments or material file, 1 the library failed while shading.";

/// Why the program stops early: a message for stderr and the exit status.
struct Fail {
    code: u8,
    message: String,
}

fn usage_error(problem: impl std::fmt::Display) -> Fail {
    Fail {
        code: 2,
        message: format!("layered: {problem}\n{SYNOPSIS}\n(layered --help for details)"),
    }
}

#[derive(Clone, Copy, PartialEq)]
enum Command {
    Eval,
    Albedo,
    Pdf,
    Describe,
}

struct Args {
    command: Command,
    file: String,
    name: Option<String>,
    wi: [f32; 3],
    wo: Option<[f32; 3]>,
    samples: u32,
    seed: u64,
    json: bool,
    /// Constant texels answering texture ids (`--texel ID=X,Y,Z[,W]`).
    texels: Vec<(i32, [f32; 4])>,
}

/// `--texel ID=X,Y,Z[,W]` (or `ID=V`, a scalar replicated).
fn parse_texel(s: &str) -> Result<(i32, [f32; 4]), Fail> {
    let bad = || {
        usage_error(format!(
            "--texel expects ID=X,Y,Z[,W] (ID an integer >= 1, finite numbers), got \"{s}\""
        ))
    };
    let (id, v) = s.split_once('=').ok_or_else(bad)?;
    let id = id
        .trim()
        .parse::<i32>()
        .ok()
        .filter(|i| *i >= 1)
        .ok_or_else(bad)?;
    let parts: Vec<f32> = v
        .split(',')
        .map(|x| x.trim().parse::<f32>().ok().filter(|x| x.is_finite()))
        .collect::<Option<_>>()
        .ok_or_else(bad)?;
    let t = match parts[..] {
        [x] => [x, x, x, 0.0],
        [x, y, z] => [x, y, z, 0.0],
        [x, y, z, w] => [x, y, z, w],
        _ => return Err(bad()),
    };
    Ok((id, t))
}

/// The texture callback of `--texel`: the texel given for the id (every id the material names
/// has one: `load` checks).
unsafe extern "C" fn cli_texture(
    user: *mut std::ffi::c_void,
    q: *const layered::LayeredTextureQuery,
    out: *mut f32,
) {
    // SAFETY: user is the leaked texel table of `load`; q and out are valid (library contract).
    let table = unsafe { &*(user as *const Vec<(i32, [f32; 4])>) };
    let id = unsafe { (*q).texture };
    let t = table
        .iter()
        .rev()
        .find(|(i, _)| *i == id)
        .map_or([f32::NAN; 4], |(_, t)| *t);
    for (k, v) in t.into_iter().enumerate() {
        unsafe { *out.add(k) = v };
    }
}

/// Texture ids a material names.
fn texture_ids(m: &LayeredMaterial) -> Vec<i32> {
    let mut ids = Vec::new();
    for l in &m.layers[..m.num_layers as usize] {
        let Some(kind) = layered::LayeredLayerKind::from_u32(l.kind) else {
            continue;
        };
        for f in layered::validate::fields_of(kind) {
            let t = (f.get)(l).texture;
            if t != layered::LAYERED_NO_TEXTURE {
                ids.push(t);
            }
        }
        if kind != layered::LayeredLayerKind::Medium && l.normal_map != layered::LAYERED_NO_TEXTURE
        {
            ids.push(l.normal_map);
        }
    }
    ids
}

fn parse_vec3(flag: &str, s: &str) -> Result<[f32; 3], Fail> {
    let parts: Vec<&str> = s.split(',').map(str::trim).collect();
    let bad = || {
        usage_error(format!(
            "{flag} expects three finite numbers X,Y,Z, got \"{s}\""
        ))
    };
    if parts.len() != 3 {
        return Err(bad());
    }
    let mut v = [0.0f32; 3];
    for (dst, p) in v.iter_mut().zip(&parts) {
        match p.parse::<f32>() {
            Ok(x) if x.is_finite() => *dst = x,
            _ => return Err(bad()),
        }
    }
    if v.iter().all(|&x| x == 0.0) {
        return Err(usage_error(format!("{flag} must not be the zero vector")));
    }
    Ok(v)
}

/// `Ok(None)` means --help or --version was printed.
fn parse_args(argv: &[String]) -> Result<Option<Args>, Fail> {
    let Some(first) = argv.first() else {
        return Err(usage_error("missing command"));
    };
    let command = match first.as_str() {
        "eval" => Command::Eval,
        "albedo" => Command::Albedo,
        "pdf" => Command::Pdf,
        "describe" => Command::Describe,
        "-h" | "--help" | "help" => {
            print_out(&format!("{SYNOPSIS}\n\n{DETAILS}\n"));
            return Ok(None);
        }
        "-V" | "--version" => {
            let v = ffi::layered_version();
            print_out(&format!(
                "layered {}.{}.{}\n",
                v >> 16,
                (v >> 8) & 0xff,
                v & 0xff
            ));
            return Ok(None);
        }
        other => return Err(usage_error(format!("unknown command \"{other}\""))),
    };
    let mut file = None;
    let mut name = None;
    let mut wi = None;
    let mut wo = None;
    let mut samples = None;
    let mut seed = 0u64;
    let mut json = false;
    let mut texels = Vec::new();
    let mut it = argv[1..].iter();
    while let Some(arg) = it.next() {
        let (flag, inline) = match arg.split_once('=') {
            Some((f, v)) if f.starts_with("--") => (f, Some(v.to_string())),
            _ => (arg.as_str(), None),
        };
        let mut value = |flag: &str| -> Result<String, Fail> {
            match inline.clone().or_else(|| it.next().cloned()) {
                Some(v) => Ok(v),
                None => Err(usage_error(format!("{flag} needs a value"))),
            }
        };
        match flag {
            "--wi" => wi = Some(parse_vec3("--wi", &value("--wi")?)?),
            "--wo" => wo = Some(parse_vec3("--wo", &value("--wo")?)?),
            "--samples" => {
                let v = value("--samples")?;
                match v.parse::<u32>() {
                    Ok(n) if n > 0 => samples = Some(n),
                    _ => {
                        return Err(usage_error(format!(
                            "--samples expects an integer in [1, {}], got \"{v}\"",
                            u32::MAX
                        )))
                    }
                }
            }
            "--seed" => {
                let v = value("--seed")?;
                seed = v.parse::<u64>().map_err(|_| {
                    usage_error(format!(
                        "--seed expects an unsigned 64-bit integer, got \"{v}\""
                    ))
                })?;
            }
            "--name" => name = Some(value("--name")?),
            "--texel" => texels.push(parse_texel(&value("--texel")?)?),
            "--json" if inline.is_none() => json = true,
            "-h" | "--help" => {
                print_out(&format!("{SYNOPSIS}\n\n{DETAILS}\n"));
                return Ok(None);
            }
            f if f.starts_with('-') && f.len() > 1 => {
                return Err(usage_error(format!("unknown option \"{arg}\"")))
            }
            _ => {
                if file.is_some() {
                    return Err(usage_error(format!(
                        "unexpected argument \"{arg}\" (one material file only)"
                    )));
                }
                file = Some(arg.clone());
            }
        }
    }
    let file = file.ok_or_else(|| usage_error("missing MATERIAL.json"))?;
    if command == Command::Describe {
        wi = Some(wi.unwrap_or([0.0, 0.0, 1.0]));
    }
    let wi = wi.ok_or_else(|| usage_error("missing --wi X,Y,Z"))?;
    match (command, wo) {
        (Command::Albedo, Some(_)) => return Err(usage_error("albedo takes no --wo")),
        (Command::Eval | Command::Pdf, None) => return Err(usage_error("missing --wo X,Y,Z")),
        _ => {}
    }
    let samples = samples.unwrap_or(match command {
        Command::Eval => 16384,
        Command::Albedo => 100_000,
        Command::Pdf | Command::Describe => 1,
    });
    Ok(Some(Args {
        command,
        file,
        name,
        wi,
        wo,
        samples,
        seed,
        json,
        texels,
    }))
}

/// Writes to stdout, ignoring a closed pipe (never a panic).
fn print_out(s: &str) {
    let mut out = std::io::stdout().lock();
    let _ = out.write_all(s.as_bytes());
    let _ = out.flush();
}

fn status_str(s: LayeredStatus) -> String {
    // SAFETY: layered_status_str returns a static NUL-terminated string, never NULL.
    unsafe { CStr::from_ptr(ffi::layered_status_str(s as u32)) }
        .to_string_lossy()
        .into_owned()
}

/// `FILE:LINE:COLUMN: layer L: field 'F': message (status)`.
fn material_error(file: &str, e: &LayeredError, status: LayeredStatus) -> Fail {
    let mut msg = e.message_text();
    let mut place = file.to_string();
    if e.line > 0 {
        let prefix = format!("line {}, column {}: ", e.line, e.column);
        if let Some(rest) = msg.strip_prefix(&prefix) {
            msg = rest.to_string();
        }
        place = format!("{file}:{}:{}", e.line, e.column);
    }
    if msg.is_empty() {
        msg = "invalid material".into();
    }
    Fail {
        code: 2,
        message: format!("layered: {place}: {msg} ({})", status_str(status)),
    }
}

fn load(args: &Args) -> Result<Box<LayeredMaterial>, Fail> {
    let text = std::fs::read(&args.file).map_err(|e| Fail {
        code: 2,
        message: format!("layered: cannot read {}: {e}", args.file),
    })?;
    let name = match &args.name {
        Some(n) => {
            Some(CString::new(n.as_str()).map_err(|_| usage_error("--name contains a NUL byte"))?)
        }
        None => None,
    };
    let mut m = Box::new(LayeredMaterial::new());
    let mut err = LayeredError::default();
    // SAFETY: the text pointer/length come from one Vec, name is NULL or NUL-terminated, the
    // outputs are valid for writes.
    let s = unsafe {
        ffi::layered_material_from_json(
            text.as_ptr() as *const c_char,
            text.len(),
            name.as_ref().map_or(std::ptr::null(), |n| n.as_ptr()),
            &mut *m,
            &mut err,
        )
    };
    if s != LayeredStatus::Ok {
        return Err(material_error(&args.file, &err, s));
    }
    // The loader accepts texture ids (the host sets the callback); the CLI answers them with
    // the constant texels of --texel.
    if !args.texels.is_empty() {
        if let Some(id) = texture_ids(&m)
            .into_iter()
            .find(|id| !args.texels.iter().any(|(i, _)| i == id))
        {
            return Err(usage_error(format!(
                "the material names texture {id} but no --texel {id}=X,Y,Z[,W] is given"
            )));
        }
        // The table lives as long as the process (the material keeps a pointer to it).
        let table: &'static Vec<(i32, [f32; 4])> = Box::leak(Box::new(args.texels.clone()));
        m.texture_fn = Some(cli_texture);
        m.texture_user = table as *const _ as *mut std::ffi::c_void;
    }
    let mut err = LayeredError::default();
    // SAFETY: `m` is a valid material, `err` writable.
    let s = unsafe { ffi::layered_validate(&*m, &mut err) };
    if s != LayeredStatus::Ok {
        let mut f = material_error(&args.file, &err, s);
        if s == LayeredStatus::TextureMissing {
            f.message
                .push_str("; give the command-line tool constant texels with --texel ID=X,Y,Z[,W]");
        }
        return Err(f);
    }
    Ok(m)
}

fn shading_failure(what: &str, s: LayeredStatus) -> Fail {
    let code = match s {
        LayeredStatus::InvalidDirection | LayeredStatus::InvalidArgument => 2,
        _ => 1,
    };
    Fail {
        code,
        message: format!(
            "layered: {what} failed: {} (status {})",
            status_str(s),
            s as u32
        ),
    }
}

/// A float as JSON with its shortest decimal form (0.8, not 0.800000011920929); null if
/// not finite.
fn num(x: f64) -> Value {
    let shortest = if x.is_finite() && (x as f32) as f64 == x {
        format!("{}", x as f32).parse::<f64>().unwrap_or(x)
    } else {
        x
    };
    serde_json::Number::from_f64(shortest).map_or(Value::Null, Value::Number)
}

fn rgb(v: [f64; 3]) -> Value {
    Value::Array(v.iter().map(|&x| num(x)).collect())
}

fn to64(v: [f32; 3]) -> [f64; 3] {
    v.map(f64::from)
}

fn fmt3(v: [f64; 3]) -> String {
    format!("{:.6} {:.6} {:.6}", v[0], v[1], v[2])
}

/// Running mean and standard error of the mean.
#[derive(Clone, Copy, Default)]
struct Acc {
    sum: f64,
    sumsq: f64,
}

impl Acc {
    fn add(&mut self, x: f64) {
        self.sum += x;
        self.sumsq += x * x;
    }
    fn mean(&self, n: u64) -> f64 {
        self.sum / n as f64
    }
    fn stderr(&self, n: u64) -> f64 {
        if n < 2 {
            return 0.0;
        }
        let nf = n as f64;
        let mean = self.sum / nf;
        let var = ((self.sumsq - nf * mean * mean) / (nf - 1.0)).max(0.0);
        (var / nf).sqrt()
    }
}

fn run(argv: &[String]) -> Result<(), Fail> {
    let Some(args) = parse_args(argv)? else {
        return Ok(());
    };
    let m = load(&args)?;
    let n = args.samples;
    let wi = args.wi;
    let line = match args.command {
        Command::Describe => describe(&m),
        Command::Eval => {
            let wo = args.wo.unwrap_or_default();
            let mut f = [0.0f32; 3];
            let mut stats = LayeredEvalStats::default();
            let t = Instant::now();
            // SAFETY: all pointers are valid for the documented sizes; point may be NULL.
            let s = unsafe {
                ffi::layered_eval_ex(
                    &*m,
                    std::ptr::null(),
                    wi.as_ptr(),
                    wo.as_ptr(),
                    args.seed,
                    n,
                    f.as_mut_ptr(),
                    &mut stats,
                )
            };
            let ns = t.elapsed().as_nanos() as f64 / f64::from(n);
            if s != LayeredStatus::Ok {
                return Err(shading_failure("eval", s));
            }
            let (f, se) = (to64(f), to64(stats.std_error));
            if args.json {
                json!({
                    "command": "eval",
                    "wi": rgb(to64(wi)),
                    "wo": rgb(to64(wo)),
                    "f": rgb(f),
                    "stderr": rgb(se),
                    "samples": n,
                    "seed": args.seed,
                    "ns_per_call": num(ns.round()),
                    "cap_hits": stats.cap_hits,
                    "vertices": stats.vertices,
                })
                .to_string()
            } else {
                format!(
                    "f = {} (± {}), cosine not included\n{n} samples, seed {}, {ns:.0} ns per sample, {} cap hits",
                    fmt3(f),
                    fmt3(se),
                    args.seed,
                    stats.cap_hits
                )
            }
        }
        Command::Albedo => {
            let mut refl = [Acc::default(); 3];
            let mut tran = [Acc::default(); 3];
            let mut total = [Acc::default(); 3];
            let (mut cap_hits, mut absorbed) = (0u64, 0u64);
            let t = Instant::now();
            for i in 0..u64::from(n) {
                let mut smp = LayeredSample::default();
                // SAFETY: wi is 3 floats, smp writable; point may be NULL.
                let s = unsafe {
                    ffi::layered_sample(
                        &*m,
                        std::ptr::null(),
                        wi.as_ptr(),
                        args.seed.wrapping_add(i),
                        &mut smp,
                    )
                };
                if s != LayeredStatus::Ok {
                    return Err(shading_failure("sample", s));
                }
                if smp.flags & LAYERED_SAMPLE_CAP_HIT != 0 {
                    cap_hits += 1;
                }
                let is_r = smp.flags & LAYERED_SAMPLE_REFLECTION != 0;
                let is_t = smp.flags & LAYERED_SAMPLE_TRANSMISSION != 0 && !is_r;
                if !is_r && !is_t {
                    absorbed += 1;
                }
                for c in 0..3 {
                    let w = if is_r || is_t {
                        f64::from(smp.weight[c])
                    } else {
                        0.0
                    };
                    refl[c].add(if is_r { w } else { 0.0 });
                    tran[c].add(if is_t { w } else { 0.0 });
                    total[c].add(w);
                }
            }
            let ns = t.elapsed().as_nanos() as f64 / f64::from(n);
            let nn = u64::from(n);
            let mean = |a: &[Acc; 3]| [a[0].mean(nn), a[1].mean(nn), a[2].mean(nn)];
            let se = |a: &[Acc; 3]| [a[0].stderr(nn), a[1].stderr(nn), a[2].stderr(nn)];
            if args.json {
                json!({
                    "command": "albedo",
                    "wi": rgb(to64(wi)),
                    "reflect": rgb(mean(&refl)),
                    "transmit": rgb(mean(&tran)),
                    "albedo": rgb(mean(&total)),
                    "stderr": rgb(se(&total)),
                    "stderr_reflect": rgb(se(&refl)),
                    "stderr_transmit": rgb(se(&tran)),
                    "samples": n,
                    "seed": args.seed,
                    "ns_per_call": num(ns.round()),
                    "cap_hits": cap_hits,
                    "absorbed": absorbed,
                })
                .to_string()
            } else {
                format!(
                    "reflect  = {} (± {})\ntransmit = {} (± {})\ntotal    = {} (± {})\n{n} samples, seed {}, {ns:.0} ns per sample, {absorbed} absorbed, {cap_hits} cap hits",
                    fmt3(mean(&refl)),
                    fmt3(se(&refl)),
                    fmt3(mean(&tran)),
                    fmt3(se(&tran)),
                    fmt3(mean(&total)),
                    fmt3(se(&total)),
                    args.seed
                )
            }
        }
        Command::Pdf => {
            let wo = args.wo.unwrap_or_default();
            let mut acc = Acc::default();
            let t = Instant::now();
            for i in 0..u64::from(n) {
                let mut p = 0.0f32;
                // SAFETY: wi, wo are 3 floats, p writable; point may be NULL.
                let s = unsafe {
                    ffi::layered_pdf(
                        &*m,
                        std::ptr::null(),
                        wi.as_ptr(),
                        wo.as_ptr(),
                        args.seed.wrapping_add(i),
                        &mut p,
                    )
                };
                if s != LayeredStatus::Ok {
                    return Err(shading_failure("pdf", s));
                }
                acc.add(f64::from(p));
            }
            let ns = t.elapsed().as_nanos() as f64 / f64::from(n);
            let nn = u64::from(n);
            if args.json {
                json!({
                    "command": "pdf",
                    "wi": rgb(to64(wi)),
                    "wo": rgb(to64(wo)),
                    "pdf": num(acc.mean(nn)),
                    "stderr": num(acc.stderr(nn)),
                    "samples": n,
                    "seed": args.seed,
                    "ns_per_call": num(ns.round()),
                })
                .to_string()
            } else {
                format!(
                    "pdf = {:.6} (± {:.6}) per sr\n{n} calls, seed {}, {ns:.0} ns per call",
                    acc.mean(nn),
                    acc.stderr(nn),
                    args.seed
                )
            }
        }
    };
    print_out(&format!("{line}\n"));
    Ok(())
}

fn main() -> ExitCode {
    let argv: Vec<String> = std::env::args_os()
        .skip(1)
        .map(|a| a.to_string_lossy().into_owned())
        .collect();
    match run(&argv) {
        Ok(()) => ExitCode::SUCCESS,
        Err(f) => {
            let _ = writeln!(std::io::stderr(), "{}", f.message);
            ExitCode::from(f.code)
        }
    }
}

/// `layered describe`: the stack as resolved at a default shading point.
fn describe(m: &LayeredMaterial) -> String {
    use layered::stack::{resolve_with, Note, Reduce};
    let mut notes = Vec::new();
    let stack = match resolve_with(m, &Default::default(), Reduce::All, &mut |n| notes.push(n)) {
        Ok(s) => s,
        Err(s) => return format!("cannot resolve the stack: {}", s.as_str()),
    };
    let mut out = format!(
        "{} interface(s), exterior IOR {} above{}\n",
        stack.n(),
        m.exterior_ior,
        if stack.transmissive() {
            format!(
                ", {} below (transmissive)",
                stack
                    .interfaces
                    .last()
                    .map_or(m.exterior_ior, |i| i.eta_below)
            )
        } else {
            ", opaque base".into()
        }
    );
    for n in &notes {
        let line = match *n {
            Note::Interface {
                layer,
                index,
                above,
                below,
                smooth,
            } => {
                let it = &stack.interfaces[index];
                let kind = match it.kind {
                    layered::interface::Kind::Dielectric if above == below => {
                        "null (pass-through)".to_string()
                    }
                    layered::interface::Kind::Dielectric => "dielectric".to_string(),
                    layered::interface::Kind::Conductor { .. } => "conductor".to_string(),
                    layered::interface::Kind::Diffuse { .. } => "diffuse".to_string(),
                };
                let rough = if smooth {
                    "smooth (delta lobes)".to_string()
                } else if matches!(it.kind, layered::interface::Kind::Diffuse { .. }) {
                    "Lambertian".to_string()
                } else {
                    format!("GGX alpha ({}, {})", it.ggx.ax, it.ggx.ay)
                };
                let iors = if it.is_opaque() {
                    format!("under IOR {above}")
                } else {
                    format!("IOR {above} above / {below} below")
                };
                let l = &m.layers[layer];
                let mut extra = String::new();
                if it.ms {
                    extra.push_str(", multiple scattering (energy conserving)");
                }
                if let Some(f) = it.film {
                    extra.push_str(&format!(
                        ", thin film {} nm of IOR {} (interference in RGB)",
                        f.thickness_nm, f.ior
                    ));
                }
                if let Some(fr) = it.frame {
                    extra.push_str(&format!(
                        ", normal map tilted to ({:.3}, {:.3}, {:.3}){}",
                        fr.n.x,
                        fr.n.y,
                        fr.n.z,
                        if it.smooth {
                            " (smooth: blocked behind the tilted normal)"
                        } else {
                            " (microfacet-based: perturbed facet and a mirror facet)"
                        }
                    ));
                }
                if l.coverage.texture != layered::LAYERED_NO_TEXTURE {
                    extra.push_str(&format!(", coverage texture {}", l.coverage.texture));
                } else if l.coverage.value[0] < 1.0 {
                    extra.push_str(&format!(
                        ", coverage {} (BSDF = c f(with) + (1 - c) f(without this layer and the media below it))",
                        l.coverage.value[0]
                    ));
                }
                format!("layer {layer}: interface {index}, {kind}, {iors}, {rough}{extra}")
            }
            Note::Medium { layer, gap } => {
                let l = &m.layers[layer];
                let textured = l.sggx_diag.texture != 0 || l.sggx_offdiag.texture != 0;
                let phase = if layered::validate::is_sggx(l) && textured {
                    "SGGX microflakes, S textured".to_string()
                } else if layered::validate::is_sggx(l) {
                    let (d, o) = (l.sggx_diag.value, l.sggx_offdiag.value);
                    let s = layered::sggx::Sggx::new(&[d[0], d[1], d[2], o[0], o[1], o[2]]);
                    let e = s.entries();
                    let ev = s.eigenvalues();
                    format!(
                        "SGGX microflakes, S normalised [{:.4}, {:.4}, {:.4}, {:.4}, {:.4}, {:.4}] (projected areas {:.3}, {:.3}, {:.3} along its axes)",
                        e[0], e[1], e[2], e[3], e[4], e[5], ev.x.sqrt(), ev.y.sqrt(), ev.z.sqrt()
                    )
                } else {
                    format!("g {}", l.g.value[0])
                };
                format!(
                    "layer {layer}: medium in gap {gap}, thickness {}, sigma_t {:?}, albedo {:?}, {phase}",
                    l.thickness.value[0], l.sigma_t.value, l.albedo.value
                )
            }
            Note::IsotropicSggx { layer } => {
                format!("layer {layer}: SGGX matrix a multiple of the identity: isotropic, evaluated as g = 0")
            }
            Note::Merged { layer } => {
                format!("layer {layer}: null or index-matched interface, gaps around it merged")
            }
            Note::EmptyMedium { layer } => {
                format!("layer {layer}: empty medium (zero thickness or sigma_t), removed")
            }
            Note::Uncovered { layer } => {
                format!("layer {layer}: coverage 0 here, left out")
            }
            Note::BelowOpaque { layer } => {
                format!("layers {layer}..: below the opaque base, never reached, dropped")
            }
        };
        out.push_str(&line);
        out.push('\n');
    }
    if layered::estimator::single_interface(&stack).is_some_and(|i| !i.stochastic()) {
        out.push_str("single interface: evaluated in closed form\n");
    }
    out
}
