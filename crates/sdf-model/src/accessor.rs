//! Reading accessors of any component type as floats: `KHR_mesh_quantization` stores
//! positions, normals and texture coordinates as 8- or 16-bit integers, normalised or not.

use crate::error::{Error, Result};
use gltf::accessor::{DataType, Item, Iter};

/// The buffers of an opened file, as the `gltf` reader wants them.
pub(crate) type Buffers<'a> = &'a [Vec<u8>];

/// An accessor's elements as `N` floats each, dequantised as glTF specifies for normalised
/// integers (`max(c / 127, −1)` for `i8`, `c / 255` for `u8`, and so on); unnormalised
/// integers keep their value. [`crate::check_primitive`] has checked types and bounds.
pub(crate) fn read_floats<const N: usize>(
    accessor: &gltf::Accessor,
    buffers: Buffers,
    what: &str,
) -> Result<Vec<[f32; N]>>
where
    [i8; N]: Item,
    [u8; N]: Item,
    [i16; N]: Item,
    [u16; N]: Item,
    [u32; N]: Item,
    [f32; N]: Item,
{
    if accessor.count() == 0 {
        return Ok(Vec::new());
    }
    let normalized = accessor.normalized();
    fn convert<T: Copy, const N: usize>(
        it: Option<Iter<'_, [T; N]>>,
        f: impl Fn(T) -> f32,
    ) -> Option<Vec<[f32; N]>>
    where
        [T; N]: Item,
    {
        Some(it?.map(|e| e.map(&f)).collect())
    }
    let get = |b: gltf::Buffer| buffers.get(b.index()).map(|d| &d[..]);
    let a = accessor.clone();
    let out = match (accessor.data_type(), normalized) {
        (DataType::F32, _) => convert(Iter::<[f32; N]>::new(a, get), |c| c),
        (DataType::I8, true) => convert(Iter::<[i8; N]>::new(a, get), |c| {
            (c as f32 / 127.0).max(-1.0)
        }),
        (DataType::U8, true) => convert(Iter::<[u8; N]>::new(a, get), |c| c as f32 / 255.0),
        (DataType::I16, true) => convert(Iter::<[i16; N]>::new(a, get), |c| {
            (c as f32 / 32767.0).max(-1.0)
        }),
        (DataType::U16, true) => convert(Iter::<[u16; N]>::new(a, get), |c| c as f32 / 65535.0),
        (DataType::I8, false) => convert(Iter::<[i8; N]>::new(a, get), |c| c as f32),
        (DataType::U8, false) => convert(Iter::<[u8; N]>::new(a, get), |c| c as f32),
        (DataType::I16, false) => convert(Iter::<[i16; N]>::new(a, get), |c| c as f32),
        (DataType::U16, false) => convert(Iter::<[u16; N]>::new(a, get), |c| c as f32),
        (DataType::U32, _) => convert(Iter::<[u32; N]>::new(a, get), |c| c as f32),
    };
    let out = out.ok_or_else(|| {
        Error::Malformed(format!(
            "malformed glTF: the {what} accessor {} cannot be read from its buffer",
            accessor.index()
        ))
    })?;
    if out.len() != accessor.count() {
        return Err(Error::Malformed(format!(
            "malformed glTF: the {what} accessor {} gave {} of its {} elements",
            accessor.index(),
            out.len(),
            accessor.count()
        )));
    }
    Ok(out)
}

/// An index or joint accessor's elements as `u32`.
pub(crate) fn read_indices(accessor: &gltf::Accessor, buffers: Buffers) -> Result<Vec<u32>> {
    if accessor.count() == 0 {
        return Ok(Vec::new());
    }
    let get = |b: gltf::Buffer| buffers.get(b.index()).map(|d| &d[..]);
    let a = accessor.clone();
    let out: Option<Vec<u32>> = match accessor.data_type() {
        DataType::U8 => Iter::<u8>::new(a, get).map(|i| i.map(u32::from).collect()),
        DataType::U16 => Iter::<u16>::new(a, get).map(|i| i.map(u32::from).collect()),
        DataType::U32 => Iter::<u32>::new(a, get).map(|i| i.collect()),
        other => {
            return Err(Error::Malformed(format!(
                "malformed glTF: index accessor {} is {other:?}",
                accessor.index()
            )));
        }
    };
    out.filter(|v| v.len() == accessor.count()).ok_or_else(|| {
        Error::Malformed(format!(
            "malformed glTF: index accessor {} cannot be read from its buffer",
            accessor.index()
        ))
    })
}

/// Triangles of a primitive's index list in its mode (triangles, strip or fan), wound as
/// the glTF specification orders them; `None` for points and lines.
pub(crate) fn triangles(mode: gltf::mesh::Mode, indices: &[u32]) -> Option<Vec<[u32; 3]>> {
    use gltf::mesh::Mode;
    let n = indices.len();
    Some(match mode {
        Mode::Triangles => indices
            .chunks_exact(3)
            .map(|c| [c[0], c[1], c[2]])
            .collect(),
        // Every other strip triangle is listed clockwise: swap to keep one winding.
        Mode::TriangleStrip => (2..n)
            .map(|i| {
                if i % 2 == 0 {
                    [indices[i - 2], indices[i - 1], indices[i]]
                } else {
                    [indices[i - 1], indices[i - 2], indices[i]]
                }
            })
            .collect(),
        Mode::TriangleFan => (2..n)
            .map(|i| [indices[i - 1], indices[i], indices[0]])
            .collect(),
        _ => return None,
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use gltf::mesh::Mode;

    #[test]
    fn strips_and_fans_keep_one_winding() {
        // A quad 0-1-2-3 counter-clockwise, as a strip (0 1 3 2) and as a fan (0 1 2 3).
        let p = [[0.0, 0.0], [1.0, 0.0], [1.0, 1.0], [0.0, 1.0]];
        let area = |t: [u32; 3]| {
            let [a, b, c] = t.map(|i| p[i as usize]);
            (b[0] - a[0]) * (c[1] - a[1]) - (b[1] - a[1]) * (c[0] - a[0])
        };
        for (mode, idx) in [
            (Mode::TriangleStrip, [0, 1, 3, 2]),
            (Mode::TriangleFan, [0, 1, 2, 3]),
        ] {
            let t = triangles(mode, &idx).unwrap();
            assert_eq!(t.len(), 2);
            assert!(t.iter().all(|&t| area(t) > 0.0), "{mode:?}: {t:?}");
        }
        assert!(triangles(Mode::Lines, &[0, 1]).is_none());
        assert!(triangles(Mode::TriangleStrip, &[0, 1]).unwrap().is_empty());
    }
}
