//! ParaView output (`run --paraview`): one VTK XML unstructured grid (`.vtu`) per snapshot, the
//! particles as vertex cells with the snapshot's columns as point data, and a `.pvd` collection
//! that gives ParaView the series with its times.
//!
//! Written here rather than through `vtkio`: the subset needed is a header and raw little-endian
//! arrays (VTK's "appended raw" encoding, each array preceded by its byte count as a UInt64),
//! which holds the values bit for bit and reads fast for a million particles.

use std::fmt::Write as _;

use sph::Snapshot;

/// Array types of the file (VTK's names).
enum Data {
    F64(Vec<f64>),
    U32(Vec<u32>),
    I64(Vec<i64>),
    U8(Vec<u8>),
}

impl Data {
    fn vtk_type(&self) -> &'static str {
        match self {
            Data::F64(_) => "Float64",
            Data::U32(_) => "UInt32",
            Data::I64(_) => "Int64",
            Data::U8(_) => "UInt8",
        }
    }

    fn append_to(&self, out: &mut Vec<u8>) {
        let start = out.len();
        out.extend_from_slice(&0u64.to_le_bytes());
        match self {
            Data::F64(v) => v
                .iter()
                .for_each(|x| out.extend_from_slice(&x.to_le_bytes())),
            Data::U32(v) => v
                .iter()
                .for_each(|x| out.extend_from_slice(&x.to_le_bytes())),
            Data::I64(v) => v
                .iter()
                .for_each(|x| out.extend_from_slice(&x.to_le_bytes())),
            Data::U8(v) => out.extend_from_slice(v),
        }
        let bytes = (out.len() - start - 8) as u64;
        out[start..start + 8].copy_from_slice(&bytes.to_le_bytes());
    }
}

struct Array {
    name: &'static str,
    components: usize,
    data: Data,
}

/// Points and vectors always have three components in VTK: the missing axes are 0.
fn xyz<const D: usize>(v: &[sph::Vector<D>]) -> Vec<f64> {
    v.iter()
        .flat_map(|p| (0..3).map(move |k| if k < D { p[k] } else { 0.0 }))
        .collect()
}

/// The `.vtu` file of a snapshot.
pub fn vtu_bytes<const D: usize>(s: &Snapshot<D>) -> Vec<u8> {
    let n = s.len();
    let scalar = |name, v: &[f64]| Array {
        name,
        components: 1,
        data: Data::F64(v.to_vec()),
    };
    let point_data = [
        Array {
            name: "v",
            components: 3,
            data: Data::F64(xyz(&s.v)),
        },
        scalar("m", &s.m),
        scalar("rho", &s.rho),
        scalar("p", &s.p),
        scalar("u", &s.u),
        scalar("h", &s.h),
        Array {
            name: "tag",
            components: 1,
            data: Data::U32(s.tag.clone()),
        },
    ];
    let points = Array {
        name: "Points",
        components: 3,
        data: Data::F64(xyz(&s.x)),
    };
    let cells = [
        Array {
            name: "connectivity",
            components: 1,
            data: Data::I64((0..n as i64).collect()),
        },
        Array {
            name: "offsets",
            components: 1,
            data: Data::I64((1..=n as i64).collect()),
        },
        Array {
            name: "types",
            components: 1,
            // VTK_VERTEX
            data: Data::U8(vec![1; n]),
        },
    ];
    let mut raw = Vec::new();
    let mut head = String::new();
    let mut declare = |head: &mut String, a: &Array| {
        let _ = writeln!(
            head,
            r#"        <DataArray type="{}" Name="{}" NumberOfComponents="{}" format="appended" offset="{}"/>"#,
            a.data.vtk_type(),
            a.name,
            a.components,
            raw.len()
        );
        a.data.append_to(&mut raw);
    };
    head.push_str("<?xml version=\"1.0\"?>\n");
    head.push_str(
        "<VTKFile type=\"UnstructuredGrid\" version=\"1.0\" byte_order=\"LittleEndian\" \
         header_type=\"UInt64\">\n  <UnstructuredGrid>\n",
    );
    let _ = writeln!(
        head,
        "    <FieldData>\n      <DataArray type=\"Float64\" Name=\"TimeValue\" \
         NumberOfTuples=\"1\" format=\"ascii\">{:e}</DataArray>\n    </FieldData>",
        s.t
    );
    let _ = writeln!(
        head,
        r#"    <Piece NumberOfPoints="{n}" NumberOfCells="{n}">"#
    );
    head.push_str("      <PointData Scalars=\"rho\" Vectors=\"v\">\n");
    point_data.iter().for_each(|a| declare(&mut head, a));
    head.push_str("      </PointData>\n      <Points>\n");
    declare(&mut head, &points);
    head.push_str("      </Points>\n      <Cells>\n");
    cells.iter().for_each(|a| declare(&mut head, a));
    head.push_str(
        "      </Cells>\n    </Piece>\n  </UnstructuredGrid>\n  <AppendedData encoding=\"raw\">\n_",
    );
    let mut out = head.into_bytes();
    out.extend_from_slice(&raw);
    out.extend_from_slice(b"\n  </AppendedData>\n</VTKFile>\n");
    out
}

/// The `.pvd` collection of `(time, file relative to the .pvd)` entries.
pub fn pvd_bytes(entries: &[(f64, String)]) -> Vec<u8> {
    let mut s = String::from(
        "<?xml version=\"1.0\"?>\n<VTKFile type=\"Collection\" version=\"0.1\" \
         byte_order=\"LittleEndian\">\n  <Collection>\n",
    );
    for (t, file) in entries {
        let _ = writeln!(
            s,
            r#"    <DataSet timestep="{t:e}" group="" part="0" file="{file}"/>"#
        );
    }
    s.push_str("  </Collection>\n</VTKFile>\n");
    s.into_bytes()
}

#[cfg(test)]
mod tests {
    use super::*;
    use sph::Vector;

    /// The arrays of a `.vtu` written by [`vtu_bytes`], decoded by their declared offsets.
    fn decode(bytes: &[u8]) -> Vec<(String, String, Vec<u8>)> {
        let split = bytes.windows(2).position(|w| w == b"\n_").unwrap() + 2;
        let head = std::str::from_utf8(&bytes[..split]).unwrap();
        let raw = &bytes[split..];
        let attr = |line: &str, key: &str| {
            let at = line.find(&format!(" {key}=\"")).unwrap() + key.len() + 3;
            line[at..at + line[at..].find('"').unwrap()].to_string()
        };
        head.lines()
            .filter(|l| l.contains("format=\"appended\""))
            .map(|l| {
                let off: usize = attr(l, "offset").parse().unwrap();
                let len = u64::from_le_bytes(raw[off..off + 8].try_into().unwrap()) as usize;
                (
                    attr(l, "Name"),
                    attr(l, "type"),
                    raw[off + 8..off + 8 + len].to_vec(),
                )
            })
            .collect()
    }

    fn f64s(b: &[u8]) -> Vec<f64> {
        b.chunks(8)
            .map(|c| f64::from_le_bytes(c.try_into().unwrap()))
            .collect()
    }

    #[test]
    fn vtu_arrays_hold_the_snapshot_bit_for_bit() {
        let n = 5;
        let f = |k: usize| -> Vec<f64> { (0..n).map(|i| (i * 7 + k) as f64 / 3.0 - 1.0).collect() };
        let s = Snapshot::<2> {
            t: 0.125,
            x: (0..n).map(|i| Vector::<2>::new(f(0)[i], f(1)[i])).collect(),
            v: (0..n)
                .map(|i| Vector::<2>::new(f(2)[i], -f(3)[i]))
                .collect(),
            m: f(4),
            rho: f(5),
            p: f(6),
            u: f(7),
            h: f(8),
            tag: vec![0, 1, 1, 0, 1],
        };
        let bytes = vtu_bytes(&s);
        let arrays = decode(&bytes);
        let names: Vec<&str> = arrays.iter().map(|a| a.0.as_str()).collect();
        assert_eq!(
            names,
            [
                "v",
                "m",
                "rho",
                "p",
                "u",
                "h",
                "tag",
                "Points",
                "connectivity",
                "offsets",
                "types"
            ]
        );
        let get = |name: &str| &arrays.iter().find(|a| a.0 == name).unwrap().2;
        let pts = f64s(get("Points"));
        let vel = f64s(get("v"));
        for i in 0..n {
            assert_eq!(pts[3 * i..3 * i + 3], [s.x[i][0], s.x[i][1], 0.0]);
            assert_eq!(vel[3 * i..3 * i + 3], [s.v[i][0], s.v[i][1], 0.0]);
        }
        for (name, col) in [
            ("m", &s.m),
            ("rho", &s.rho),
            ("p", &s.p),
            ("u", &s.u),
            ("h", &s.h),
        ] {
            let got = f64s(get(name));
            assert!(
                got.iter().zip(col).all(|(a, b)| a.to_bits() == b.to_bits()),
                "{name}"
            );
        }
        let tags: Vec<u32> = get("tag")
            .chunks(4)
            .map(|c| u32::from_le_bytes(c.try_into().unwrap()))
            .collect();
        assert_eq!(tags, s.tag);
        assert_eq!(get("types"), &vec![1u8; n]);
        let offsets: Vec<i64> = get("offsets")
            .chunks(8)
            .map(|c| i64::from_le_bytes(c.try_into().unwrap()))
            .collect();
        assert_eq!(offsets, [1, 2, 3, 4, 5]);
        let text = String::from_utf8_lossy(&bytes);
        assert!(text.contains(r#"NumberOfPoints="5" NumberOfCells="5""#));
        assert!(text.contains(">1.25e-1</DataArray>"));
        assert!(text.ends_with("</AppendedData>\n</VTKFile>\n"));
    }

    #[test]
    fn pvd_lists_the_files_with_their_times() {
        let pvd = pvd_bytes(&[(0.0, "0000-t0.vtu".into()), (0.05, "0001-t0.05.vtu".into())]);
        let text = String::from_utf8(pvd).unwrap();
        assert!(text.contains(r#"<DataSet timestep="0e0" group="" part="0" file="0000-t0.vtu"/>"#));
        assert!(text.contains(r#"timestep="5e-2" group="" part="0" file="0001-t0.05.vtu""#));
        assert_eq!(text.matches("<DataSet").count(), 2);
    }
}
