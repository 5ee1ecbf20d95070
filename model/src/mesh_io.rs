//! Reading workpiece meshes: binary and ASCII STL (`stl_io`) and OBJ (`tobj`).

use std::path::Path;

use nalgebra::Isometry3;

use crate::error::{CellError, ErrorKind};
use crate::geometry::P3;
use crate::workpiece::Mesh;

/// Smallest triangle area kept (m²); smaller ones are degenerate and dropped.
pub const MIN_TRIANGLE_AREA: f64 = 1e-12;

/// What loading found besides the mesh.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct MeshStats {
    /// Triangles in the file.
    pub read: usize,
    /// Degenerate (zero-area or non-finite) triangles dropped.
    pub dropped: usize,
}

/// Reads a mesh, scales it to metres and places it in the world with `pose`.
///
/// # Errors
/// An unreadable file, an unknown extension, a parse error, or no non-degenerate triangle.
/// `path` names the file in messages and chooses the format by extension; `bytes` is its content.
pub fn load_mesh(
    path: &Path,
    bytes: Vec<u8>,
    scale: f64,
    pose: &Isometry3<f64>,
) -> Result<(Mesh, MeshStats), CellError> {
    let ext = path.extension().and_then(|e| e.to_str()).map(str::to_ascii_lowercase);
    let (verts, tris): (Vec<[f64; 3]>, Vec<[u32; 3]>) = match ext.as_deref() {
        Some("stl") => {
            let mut cur = std::io::Cursor::new(bytes);
            let m = stl_io::read_stl(&mut cur).map_err(|e| {
                CellError::new(ErrorKind::Syntax, path, None, format!("not a valid STL file: {e}"))
            })?;
            let v = m
                .vertices
                .iter()
                .map(|v| [f64::from(v.0[0]), f64::from(v.0[1]), f64::from(v.0[2])])
                .collect();
            let t = m.faces.iter().map(|f| f.vertices.map(|i| i as u32)).collect();
            (v, t)
        }
        Some("obj") => {
            let opts =
                tobj::LoadOptions { triangulate: true, single_index: true, ..Default::default() };
            let (models, _) = tobj::load_obj_buf(&mut std::io::Cursor::new(bytes), &opts, |_| {
                Ok((Vec::new(), Default::default()))
            })
            .map_err(|e| {
                CellError::new(ErrorKind::Syntax, path, None, format!("not a valid OBJ file: {e}"))
            })?;
            let mut v = Vec::new();
            let mut t = Vec::new();
            for m in models {
                let base = v.len() as u32;
                for p in m.mesh.positions.chunks_exact(3) {
                    v.push([f64::from(p[0]), f64::from(p[1]), f64::from(p[2])]);
                }
                for f in m.mesh.indices.chunks_exact(3) {
                    t.push([base + f[0], base + f[1], base + f[2]]);
                }
            }
            (v, t)
        }
        _ => {
            return Err(CellError::new(
                ErrorKind::Invalid,
                path,
                None,
                "unknown mesh format: the extension must be .stl or .obj",
            ));
        }
    };
    if let Some((i, v)) = verts.iter().enumerate().find(|(_, v)| !v.iter().all(|x| x.is_finite())) {
        return Err(CellError::new(
            ErrorKind::Invalid,
            path,
            None,
            format!("vertex {} has a non-finite coordinate ({}, {}, {})", i + 1, v[0], v[1], v[2]),
        ));
    }
    let vertices: Vec<P3> =
        verts.iter().map(|v| pose * P3::new(v[0] * scale, v[1] * scale, v[2] * scale)).collect();
    let mut stats = MeshStats { read: tris.len(), dropped: 0 };
    let mut triangles = Vec::with_capacity(tris.len());
    for t in tris {
        if t.iter().any(|&i| i as usize >= vertices.len()) {
            return Err(CellError::new(
                ErrorKind::Syntax,
                path,
                None,
                "a face refers to a vertex that does not exist",
            ));
        }
        let [a, b, c] = t.map(|i| vertices[i as usize]);
        let area = 0.5 * (b - a).cross(&(c - a)).norm();
        if area.is_finite() && area > MIN_TRIANGLE_AREA {
            triangles.push(t);
        } else {
            stats.dropped += 1;
        }
    }
    if triangles.is_empty() {
        let why = if stats.read == 0 {
            "the mesh has no triangles".to_string()
        } else {
            format!("all {} triangles are degenerate (zero area or non-finite)", stats.read)
        };
        return Err(CellError::new(ErrorKind::Mesh, path, None, why));
    }
    Ok((Mesh { vertices, triangles }, stats))
}
