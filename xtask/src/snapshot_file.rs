//! Snapshot files: CSV (one row per particle or cell) or NumPy `.npz` (one array per column,
//! the same names as the CSV header). Both hold the values bit for bit: CSV prints the
//! shortest decimal that reads back to the same f64, npz stores the raw little-endian words.
//!
//! npz goes through `ndarray-npy` with its `npz` feature only: it writes numpy's own layout
//! (an uncompressed zip of `.npy` members, `numpy.load(path)["rho"]`) and keeps `zip` free of
//! compression codecs. `npyz` was the other candidate; its npz support pulls `zip` with every
//! default codec, C-built zstd and bzip2 among them, for files that are stored uncompressed.

use anyhow::{Context, Result, bail, ensure};
use ndarray::Array1;
use ndarray_npy::{NpzReader, NpzWriter};
use rayon::prelude::*;
use std::io::{Cursor, Seek, Write};
use std::path::Path;

use sph::{Snapshot, Vector};

/// Above this many particles (or cells) the default format is npz: a CSV snapshot of the blob
/// at the study's size is about 350 MB.
pub const NPZ_ABOVE: usize = 100_000;

#[derive(Clone, Copy, Debug, PartialEq, Eq, clap::ValueEnum)]
pub enum Format {
    Csv,
    Npz,
}

impl Format {
    /// The format for a run of (about) `particles` when none is asked for.
    pub fn default_for(particles: f64) -> Self {
        if particles > NPZ_ABOVE as f64 {
            Self::Npz
        } else {
            Self::Csv
        }
    }

    pub fn extension(self) -> &'static str {
        match self {
            Self::Csv => "csv",
            Self::Npz => "npz",
        }
    }

    /// The format a file name says (its extension).
    pub fn of_path(path: &Path) -> Result<Self> {
        match path.extension().and_then(|e| e.to_str()) {
            Some("csv") => Ok(Self::Csv),
            Some("npz") => Ok(Self::Npz),
            _ => bail!("{}: a snapshot file ends in .csv or .npz", path.display()),
        }
    }
}

impl std::fmt::Display for Format {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(self.extension())
    }
}

impl std::str::FromStr for Format {
    type Err = anyhow::Error;
    fn from_str(s: &str) -> Result<Self> {
        match s {
            "csv" => Ok(Self::Csv),
            "npz" => Ok(Self::Npz),
            _ => bail!("unknown snapshot format '{s}' (choose csv or npz)"),
        }
    }
}

/// Column names: `x[,y[,z]],vx[,vy[,vz]],m,rho,p,u,h,tag`.
pub fn columns<const D: usize>() -> Vec<String> {
    let axes = ["x", "y", "z"];
    let mut names: Vec<String> = axes[..D].iter().map(|a| a.to_string()).collect();
    names.extend(axes[..D].iter().map(|a| format!("v{a}")));
    names.extend(["m", "rho", "p", "u", "h", "tag"].map(String::from));
    names
}

/// The float columns of `s` in [`columns`] order (all but the tag).
fn float_columns<const D: usize>(s: &Snapshot<D>) -> Vec<Vec<f64>> {
    (0..2 * D + 5).map(|k| float_column(s, k)).collect()
}

/// Float column k of `s` in [`columns`] order.
fn float_column<const D: usize>(s: &Snapshot<D>, k: usize) -> Vec<f64> {
    match k {
        k if k < D => s.x.iter().map(|x| x[k]).collect(),
        k if k < 2 * D => s.v.iter().map(|v| v[k - D]).collect(),
        k => [&s.m, &s.rho, &s.p, &s.u, &s.h][k - 2 * D].clone(),
    }
}

/// Rebuild a snapshot from its float columns (in [`columns`] order) and tags.
fn from_columns<const D: usize>(t: f64, cols: Vec<Vec<f64>>, tag: Vec<u32>) -> Snapshot<D> {
    let n = tag.len();
    let vector = |first: usize, i: usize| Vector::<D>::from_fn(|k, _| cols[first + k][i]);
    let x = (0..n).map(|i| vector(0, i)).collect();
    let v = (0..n).map(|i| vector(D, i)).collect();
    let mut rest = cols.into_iter().skip(2 * D);
    let mut next = || rest.next().expect("five scalar columns");
    Snapshot {
        t,
        x,
        v,
        m: next(),
        rho: next(),
        p: next(),
        u: next(),
        h: next(),
        tag,
    }
}

/// The file's bytes in `format`.
#[cfg(test)]
pub fn encode<const D: usize>(s: &Snapshot<D>, format: Format) -> Result<Vec<u8>> {
    let mut out = Cursor::new(Vec::new());
    write(s, format, &mut out)?;
    Ok(out.into_inner())
}

/// Write the file in `format` to `w`. npz builds one column at a time, straight into `w`: a
/// large run's output then costs one column beside the snapshot, not two more copies of it.
pub fn write<const D: usize>(
    s: &Snapshot<D>,
    format: Format,
    w: &mut (impl Write + Seek),
) -> Result<()> {
    match format {
        Format::Csv => csv_write(s, w),
        Format::Npz => npz_write(s, w),
    }
}

fn csv_write<const D: usize>(s: &Snapshot<D>, out: &mut impl Write) -> Result<()> {
    let header = columns::<D>();
    let cols = float_columns(s);
    let mut w = csv::Writer::from_writer(&mut *out);
    w.write_record(&header)?;
    w.flush()?;
    drop(w);
    // The rows hold numbers only, which CSV never quotes, so they are formatted directly (the
    // shortest decimal that reads back to the same f64, as the csv crate writes it), in
    // chunks on rayon's pool (a `--threads 1` run's is its own thread), and written in order:
    // the same bytes as one writer's, without a string per field.
    const ROWS: usize = 2048;
    let rows = |k: usize| {
        use std::fmt::Write as _;
        let range = k * ROWS..((k + 1) * ROWS).min(s.len());
        let mut buf = String::with_capacity(range.len() * 20 * (cols.len() + 1));
        for i in range {
            for c in &cols {
                let _ = write!(buf, "{},", c[i]);
            }
            let _ = writeln!(buf, "{}", s.tag[i]);
        }
        buf
    };
    let chunks: Vec<String> = (0..s.len().div_ceil(ROWS))
        .into_par_iter()
        .map(rows)
        .collect();
    for c in &chunks {
        out.write_all(c.as_bytes())?;
    }
    out.flush()?;
    Ok(())
}

fn npz_write<const D: usize>(s: &Snapshot<D>, w: &mut (impl Write + Seek)) -> Result<()> {
    let names = columns::<D>();
    let mut npz = NpzWriter::new(w);
    for (k, name) in names.iter().take(2 * D + 5).enumerate() {
        npz.add_array(name.as_str(), &Array1::from(float_column(s, k)))?;
    }
    npz.add_array("tag", &ndarray::ArrayView1::from(&s.tag[..]))?;
    // numpy users also want the time; CSV keeps it in the file name only
    npz.add_array("t", &ndarray::arr0(s.t))?;
    npz.finish()?;
    Ok(())
}

/// The time in a snapshot file name, `KKKK-t<T>.<ext>` (CSV files carry it nowhere else).
pub fn time_in_name(path: &Path) -> Option<f64> {
    let stem = path.file_stem()?.to_str()?;
    stem.split_once("-t")?.1.parse().ok()
}

/// Read a snapshot written by [`encode`], choosing the format by the extension. The time is
/// the stored one for npz and the one in the file name for CSV.
pub fn read<const D: usize>(path: &Path) -> Result<Snapshot<D>> {
    let bytes = std::fs::read(path).with_context(|| format!("cannot read {}", path.display()))?;
    let what = || format!("{} is not a {D}D snapshot", path.display());
    match Format::of_path(path)? {
        Format::Csv => {
            let t = time_in_name(path).with_context(|| {
                format!(
                    "{}: a CSV snapshot's name gives its time, KKKK-t<T>.csv",
                    path.display()
                )
            })?;
            read_csv::<D>(&bytes, t).with_context(what)
        }
        Format::Npz => read_npz::<D>(&bytes).with_context(what),
    }
}

fn read_csv<const D: usize>(bytes: &[u8], t: f64) -> Result<Snapshot<D>> {
    let names = columns::<D>();
    let mut r = csv::Reader::from_reader(bytes);
    let header: Vec<String> = r.headers()?.iter().map(String::from).collect();
    ensure!(
        header == names,
        "its columns are {header:?}, expected {names:?}"
    );
    let mut cols: Vec<Vec<f64>> = vec![Vec::new(); names.len() - 1];
    let mut tag = Vec::new();
    for (row, rec) in r.records().enumerate() {
        let rec = rec?;
        for (k, field) in rec.iter().enumerate() {
            let bad = || format!("row {}: column {} is '{field}'", row + 1, names[k]);
            if k + 1 == names.len() {
                tag.push(field.parse::<u32>().with_context(bad)?);
            } else {
                cols[k].push(field.parse::<f64>().with_context(bad)?);
            }
        }
    }
    Ok(from_columns(t, cols, tag))
}

fn read_npz<const D: usize>(bytes: &[u8]) -> Result<Snapshot<D>> {
    let names = columns::<D>();
    let mut npz = NpzReader::new(Cursor::new(bytes))?;
    let mut column = |name: &str| -> Result<Vec<f64>> {
        let a: Array1<f64> = npz
            .by_name(name)
            .with_context(|| format!("no float array '{name}'"))?;
        Ok(a.to_vec())
    };
    let mut cols = Vec::with_capacity(names.len() - 1);
    for name in &names[..names.len() - 1] {
        cols.push(column(name)?);
    }
    let t: ndarray::Array0<f64> = npz.by_name("t").context("no scalar 't'")?;
    let tag: Array1<u32> = npz.by_name("tag").context("no u32 array 'tag'")?;
    let tag = tag.to_vec();
    for (name, c) in names.iter().zip(&cols) {
        ensure!(
            c.len() == tag.len(),
            "array '{name}' has {} entries, 'tag' {}",
            c.len(),
            tag.len()
        );
    }
    Ok(from_columns(t.into_scalar(), cols, tag))
}

#[cfg(test)]
mod tests {
    use super::*;

    fn sample<const D: usize>(n: usize) -> Snapshot<D> {
        // awkward values: subnormals, signed zero, long mantissas, huge and tiny exponents
        let val = |i: usize, k: usize| match (i + k) % 5 {
            0 => f64::from_bits(0x3fb9_9999_9999_999a ^ (i as u64 * 2_654_435_761)),
            1 => -0.0,
            2 => 5e-324 * (i + 1) as f64,
            3 => 1.0 / 3.0 * 1e300,
            _ => -(i as f64).sqrt() * 1e-7,
        };
        Snapshot {
            t: 0.123_456_789_012_345_67,
            x: (0..n)
                .map(|i| Vector::<D>::from_fn(|k, _| val(i, k)))
                .collect(),
            v: (0..n)
                .map(|i| Vector::<D>::from_fn(|k, _| val(i, k + 3)))
                .collect(),
            m: (0..n).map(|i| val(i, 7)).collect(),
            rho: (0..n).map(|i| val(i, 8)).collect(),
            p: (0..n).map(|i| val(i, 9)).collect(),
            u: (0..n).map(|i| val(i, 10)).collect(),
            h: (0..n).map(|i| val(i, 11)).collect(),
            tag: (0..n)
                .map(|i| (i as u32).wrapping_mul(2_654_435_761))
                .collect(),
        }
    }

    fn bits<const D: usize>(s: &Snapshot<D>) -> Vec<u64> {
        let mut out = vec![s.t.to_bits()];
        for c in float_columns(s) {
            out.extend(c.iter().map(|v| v.to_bits()));
        }
        out.extend(s.tag.iter().map(|&t| u64::from(t)));
        out
    }

    fn round_trip<const D: usize>() {
        let s = sample::<D>(37);
        let dir = std::env::temp_dir().join(format!("sphbench-snap-{}-{D}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let mut back = Vec::new();
        for f in [Format::Csv, Format::Npz] {
            let path = dir.join(format!("0003-t{}.{f}", s.t));
            std::fs::write(&path, encode(&s, f).unwrap()).unwrap();
            back.push(read::<D>(&path).unwrap());
        }
        std::fs::remove_dir_all(&dir).unwrap();
        assert_eq!(bits(&back[0]), bits(&s), "csv");
        assert_eq!(bits(&back[1]), bits(&s), "npz");
    }

    #[test]
    fn npz_and_csv_snapshots_read_back_bit_for_bit() {
        round_trip::<1>();
        round_trip::<2>();
        round_trip::<3>();
    }

    /// The rows formatted in parallel chunks are the bytes one csv writer gives with a string
    /// per field, across several chunks and a partial last one.
    #[test]
    fn chunked_csv_rows_are_the_csv_writers_bytes() {
        let s = sample::<3>(5000);
        let mut want = csv::Writer::from_writer(Vec::new());
        want.write_record(columns::<3>()).unwrap();
        let cols = float_columns(&s);
        for i in 0..s.len() {
            let mut row: Vec<String> = cols.iter().map(|c| c[i].to_string()).collect();
            row.push(s.tag[i].to_string());
            want.write_record(&row).unwrap();
        }
        let want = want.into_inner().unwrap();
        assert_eq!(encode(&s, Format::Csv).unwrap(), want);
    }

    #[test]
    fn npz_is_the_default_above_a_hundred_thousand_particles() {
        use crate::run::RunOptions;
        use sph::{GradientKind, SchemeKind};
        let format = |problem: &str, n: usize| {
            RunOptions::new(problem, SchemeKind::Ssph, GradientKind::Std, None, n)
                .spec()
                .unwrap()
                .snapshot_format
        };
        assert_eq!(format("sedov", 32), "csv"); // 32,768 particles
        assert_eq!(format("sedov", 64), "npz"); // 262,144
        assert_eq!(format("blob", 2), "csv"); // 24,309
        assert_eq!(format("blob", 4), "npz"); // 194,328
        assert_eq!(format("kh", 512), "npz"); // 196,608
        let forced = RunOptions {
            format: Some(Format::Csv),
            ..RunOptions::new("blob", SchemeKind::Ssph, GradientKind::Std, None, 4)
        };
        assert_eq!(forced.spec().unwrap().snapshot_format, "csv");
    }

    #[test]
    fn broken_files_are_refused_with_the_reason() {
        let dir = std::env::temp_dir().join(format!("sphbench-bad-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let s = sample::<2>(5);
        let cases: Vec<(&str, Vec<u8>, &str)> = vec![
            ("0001-t0.5.csv", encode(&s, Format::Csv).unwrap(), "columns"),
            (
                "0002-t0.5.csv",
                b"x,vx,m,rho,p,u,h,tag\n1,2,3,4,5,6,7,oops\n".to_vec(),
                "tag",
            ),
            (
                "cut.npz",
                encode(&s, Format::Npz).unwrap()[..200].to_vec(),
                "snapshot",
            ),
            ("0003-t0.5.dat", vec![], ".csv or .npz"),
            (
                "nameless.csv",
                b"x,vx,m,rho,p,u,h,tag\n".to_vec(),
                "KKKK-t<T>",
            ),
        ];
        for (name, bytes, needle) in cases {
            let path = dir.join(name);
            std::fs::write(&path, bytes).unwrap();
            let e = format!("{:#}", read::<1>(&path).unwrap_err());
            assert!(e.contains(needle), "{name}: {e}");
        }
        std::fs::remove_dir_all(&dir).unwrap();
    }
}
