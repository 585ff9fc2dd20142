//! Opening a glTF or GLB file: parsed, checked, and its buffers read from inside its folder.

use crate::error::{Error, Result};
use sdf_io::{Access, Folder, limits};
use std::path::{Path, PathBuf};

/// Required extensions that do not change how geometry and texture coordinates are stored.
pub const SUPPORTED_EXTENSIONS: &[&str] = &[
    "KHR_materials_unlit",
    "KHR_texture_transform",
    "KHR_materials_emissive_strength",
    "KHR_mesh_quantization",
];

/// Required extensions that change how geometry is stored and that [`open`] decodes into
/// plain buffers (the [`Opened`] file no longer uses them).
pub const DECODED_EXTENSIONS: &[&str] = &[crate::decompress::DRACO, crate::decompress::MESHOPT];

/// A glTF file, parsed and checked, with its buffers.
pub struct Opened {
    /// The document (validated, views checked).
    pub document: gltf::Document,
    /// The JSON text (a `.gltf` file, or a GLB's JSON chunk), rewritten where compressed
    /// geometry was decoded.
    pub json: Vec<u8>,
    /// Each buffer's bytes, padded to a multiple of 4 as the `gltf` reader expects.
    pub buffers: Vec<Vec<u8>>,
    /// The folder references resolve in.
    pub folder: Folder,
    /// Every file read, canonical, the model first (images add theirs: [`Image::file`]).
    pub files: Vec<PathBuf>,
}

/// Reads and checks a `.gltf` or `.glb` file and the buffers it names. A file named by URI
/// must be a regular file inside `path`'s folder unless `access` is [`Access::Anywhere`].
/// Draco-compressed primitives and meshopt-compressed buffer views are decoded: the
/// [`Opened`] document, JSON and buffers describe the equivalent uncompressed file, its
/// decoded data in a buffer after the file's own (meshopt fallback buffers removed).
pub fn open(path: &Path, access: Access) -> Result<Opened> {
    let bytes = sdf_io::read_file("model", path, limits::MODEL)?;
    // The JSON parser's "EOF while parsing" would hide the plain cause.
    if bytes.is_empty() {
        return Err(Error::Malformed("the file is empty".into()));
    }
    check_glb_header(&bytes)?;
    let folder = Folder::of(path, access)?;
    let mut files = vec![path.canonicalize().unwrap_or_else(|_| path.to_path_buf())];
    let gltf::Gltf { document, blob } =
        gltf::Gltf::from_slice_without_validation(&bytes).map_err(describe)?;
    // Required extensions we cannot decode would otherwise surface as puzzling validation
    // errors about missing accessor data: look before validating.
    if let Some(ext) = document
        .extensions_required()
        .find(|e| !SUPPORTED_EXTENSIONS.contains(e) && !DECODED_EXTENSIONS.contains(e))
    {
        return Err(Error::Extension(ext.into()));
    }
    let mut json = document.into_json();
    // The `gltf` crate's validation refuses required extensions it does not know itself
    // (KHR_mesh_quantization, say); these are handled here, so it need not see them.
    json.extensions_required
        .retain(|e| !SUPPORTED_EXTENSIONS.contains(&e.as_str()));
    precheck(&json)?;
    let mut json_text = if bytes.starts_with(b"glTF") {
        gltf::binary::Glb::from_slice(&bytes)
            .map_err(describe)?
            .json
            .into_owned()
    } else {
        bytes
    };
    let mut blob = blob;
    // Compressed geometry is decoded into plain buffers first, so validation, the checks
    // and every reader after see an uncompressed file (the JSON is rewritten to match).
    let mut decoded = None;
    let mut value: Option<serde_json::Value> = None;
    if json
        .extensions_used
        .iter()
        .any(|e| DECODED_EXTENSIONS.contains(&e.as_str()))
        || json
            .extensions_required
            .iter()
            .any(|e| DECODED_EXTENSIONS.contains(&e.as_str()))
    {
        let mut v: serde_json::Value = serde_json::from_slice(&json_text)
            .map_err(|e| Error::Malformed(format!("malformed glTF JSON: {e}")))?;
        let mut buffers = Vec::with_capacity(json.buffers.len());
        for (index, buffer) in json.buffers.iter().enumerate() {
            let fallback = v["buffers"]
                .get(index)
                .is_some_and(crate::decompress::is_fallback);
            if fallback {
                // A meshopt fallback buffer holds no data the decoded file needs.
                buffers.push(Vec::new());
                continue;
            }
            let (data, file) = read_buffer(
                &folder,
                index,
                buffer.uri.as_deref(),
                buffer.byte_length.0,
                &mut blob,
            )?;
            files.extend(file);
            buffers.push(data);
        }
        crate::decompress::decode(&mut v, &mut buffers)?;
        decoded = Some(buffers);
        value = Some(v);
    }
    let document = match value {
        Some(v) => {
            json_text = serde_json::to_vec(&v).map_err(|e| {
                Error::Malformed(format!("cannot write the decoded glTF JSON: {e}"))
            })?;
            let root = gltf::json::Root::from_slice(&json_text).map_err(|e| {
                Error::Malformed(format!("the decoded glTF JSON does not parse: {e}"))
            })?;
            precheck(&root)?;
            gltf::Document::from_json(root).map_err(describe)?
        }
        None => gltf::Document::from_json(json).map_err(describe)?,
    };
    crate::check_views(&document)?;
    let json = json_text;
    let buffers = match decoded {
        Some(buffers) => buffers,
        None => {
            let mut buffers = Vec::with_capacity(document.buffers().len());
            for buffer in document.buffers() {
                let uri = match buffer.source() {
                    gltf::buffer::Source::Bin => None,
                    gltf::buffer::Source::Uri(uri) => Some(uri),
                };
                let (data, file) = read_buffer(
                    &folder,
                    buffer.index(),
                    uri,
                    buffer.length() as u64,
                    &mut blob,
                )?;
                files.extend(file);
                buffers.push(data);
            }
            buffers
        }
    };
    Ok(Opened {
        document,
        json,
        buffers,
        folder,
        files,
    })
}

impl Opened {
    /// The encoded bytes of an image, its MIME type (given, or guessed from the file name) and
    /// the file it was read from, if any.
    fn image_bytes(&self, image: &gltf::Image) -> Result<(Vec<u8>, String, Option<PathBuf>)> {
        match image.source() {
            gltf::image::Source::View { view, mime_type } => {
                let data = &self.buffers[view.buffer().index()];
                // `check_views` keeps every view inside its buffer.
                let bytes = data[view.offset()..view.offset() + view.length()].to_vec();
                Ok((bytes, mime_type.to_string(), None))
            }
            gltf::image::Source::Uri { uri, mime_type } => {
                let what = format!("image {} URI", image.index());
                let (bytes, file) = read_uri(&self.folder, &what, uri, limits::IMAGE)?;
                let guessed = match uri.rsplit('.').next().map(str::to_ascii_lowercase) {
                    Some(e) if e == "jpg" || e == "jpeg" => "image/jpeg",
                    Some(e) if e == "ktx2" => "image/ktx2",
                    Some(e) if e == "webp" => "image/webp",
                    _ => "image/png",
                };
                let mime = match uri.strip_prefix("data:") {
                    Some(rest) => rest.split([';', ',']).next().filter(|m| !m.is_empty()),
                    None => mime_type,
                };
                Ok((bytes, mime.unwrap_or(guessed).to_string(), file))
            }
        }
    }

    /// An image: its encoded bytes and MIME type, and its pixels decoded within
    /// [`sdf_io::decode_image`]'s limits (a corrupt image is named here, not later).
    pub fn image(&self, image: &gltf::Image) -> Result<Image> {
        let (bytes, mime, file) = self.image_bytes(image)?;
        let pixels = sdf_io::decode_image(&bytes, Some(&mime)).map_err(|reason| Error::Image {
            index: image.index(),
            name: image
                .name()
                .map(|n| format!(" (`{n}`)"))
                .unwrap_or_default(),
            reason,
        })?;
        Ok(Image {
            pixels,
            bytes,
            mime,
            file,
        })
    }
}

/// An image of a glTF file.
pub struct Image {
    /// Decoded.
    pub pixels: image::DynamicImage,
    /// As stored.
    pub bytes: Vec<u8>,
    /// Its MIME type.
    pub mime: String,
    /// The file it was read from (canonical), if it was not in a buffer or a data URI.
    pub file: Option<PathBuf>,
}

/// Buffer `index`'s bytes (from the GLB's binary chunk when it has no URI), at least its
/// declared length and padded to a multiple of 4, with the file read, if any.
fn read_buffer(
    folder: &Folder,
    index: usize,
    uri: Option<&str>,
    declared: u64,
    blob: &mut Option<Vec<u8>>,
) -> Result<(Vec<u8>, Option<PathBuf>)> {
    let (mut data, file) = match uri {
        None => (
            blob.take()
                .ok_or_else(|| Error::Malformed("the GLB has no binary chunk".into()))?,
            None,
        ),
        Some(uri) => {
            let limit = declared
                .saturating_add(limits::BUFFER_SLACK)
                .min(limits::MODEL);
            read_uri(folder, &format!("buffer {index} URI"), uri, limit)?
        }
    };
    if (data.len() as u64) < declared {
        return Err(Error::Malformed(format!(
            "buffer {index} holds {} bytes, less than its byteLength {declared} (truncated file?)",
            data.len()
        )));
    }
    while data.len() % 4 != 0 {
        data.push(0);
    }
    Ok((data, file))
}

/// The bytes a buffer or image URI names: a `data:` URI decoded, or a file read through
/// `folder` (percent-escapes decoded), with the file's canonical path.
fn read_uri(
    folder: &Folder,
    what: &str,
    uri: &str,
    limit: u64,
) -> Result<(Vec<u8>, Option<PathBuf>)> {
    use base64::Engine;
    if let Some(rest) = uri.strip_prefix("data:") {
        let data = match rest.split_once(";base64,") {
            Some((_, data)) => data,
            None => rest.split_once(',').map_or(rest, |(_, d)| d),
        };
        let bytes = base64::engine::general_purpose::STANDARD
            .decode(data)
            .map_err(|e| Error::Malformed(format!("the {what} is a malformed data URI: {e}")))?;
        return Ok((bytes, None));
    }
    let path = if let Some(rest) = uri.strip_prefix("file://").or(uri.strip_prefix("file:")) {
        if folder.access() == Access::Confined {
            return Err(sdf_io::Error::Absolute {
                what: what.into(),
                reference: uri.into(),
                folder: folder.path().into(),
            }
            .into());
        }
        rest.to_string()
    } else if uri.contains(':') {
        return Err(Error::Malformed(format!(
            "the {what} `{uri}` uses an unsupported scheme (expected a relative path or a data URI)"
        )));
    } else {
        percent_decode(uri).map_err(|e| {
            Error::Malformed(format!(
                "the {what} `{uri}` has a percent-escape that is not UTF-8: {e}"
            ))
        })?
    };
    let file = folder.resolve(what, &path)?;
    let bytes = sdf_io::read_file(what, &file, limit)?;
    Ok((bytes, Some(file)))
}

/// Checks what the `gltf` crate's own validation indexes without checking: a primitive's
/// POSITION accessor (`"POSITION": 99` made it panic).
fn precheck(json: &gltf::json::Root) -> Result<()> {
    for (m, mesh) in json.meshes.iter().enumerate() {
        for (p, prim) in mesh.primitives.iter().enumerate() {
            for (semantic, index) in &prim.attributes {
                if index.value() >= json.accessors.len() {
                    return Err(Error::Malformed(format!(
                        "malformed glTF: mesh {m} primitive {p}: attribute {} names accessor {}, but the file has {}",
                        match semantic {
                            gltf::json::validation::Checked::Valid(s) => s.to_string(),
                            gltf::json::validation::Checked::Invalid => "(unknown)".into(),
                        },
                        index.value(),
                        json.accessors.len()
                    )));
                }
            }
        }
    }
    Ok(())
}

/// A `gltf` crate error as one line.
/// A GLB's header must give a total length of at least the header's 12 bytes: the `gltf`
/// crate subtracts 12 from it unchecked (a panic with overflow checks on, a wrapped length
/// otherwise).
fn check_glb_header(bytes: &[u8]) -> Result<()> {
    if !bytes.starts_with(b"glTF") {
        return Ok(());
    }
    let Some(length) = bytes.get(8..12) else {
        return Err(Error::Malformed(format!(
            "the GLB header is truncated ({} of its 12 bytes)",
            bytes.len()
        )));
    };
    let length = u32::from_le_bytes(length.try_into().expect("4 bytes"));
    if length < 12 {
        return Err(Error::Malformed(format!(
            "the GLB header gives a total length of {length} bytes, less than the header itself"
        )));
    }
    Ok(())
}

fn describe(e: gltf::Error) -> Error {
    Error::Malformed(match e {
        gltf::Error::Io(e) => format!("cannot read a file the model needs: {e}"),
        gltf::Error::Deserialize(e) => format!("malformed glTF JSON: {e}"),
        gltf::Error::Validation(v) => {
            let first = v
                .first()
                .map(|(p, e)| format!("{p}: {e}"))
                .unwrap_or_default();
            format!("invalid glTF ({} problems, first: {first})", v.len())
        }
        gltf::Error::Binary(e) => format!("malformed GLB: {e}"),
        // More variants exist when another crate enables the `import` feature.
        #[allow(unreachable_patterns)]
        other => other.to_string(),
    })
}

/// Decodes `%XX` escapes as the glTF importer does (`urlencoding`): a `%` not followed by
/// two hex digits stays as it is; the result must be UTF-8.
fn percent_decode(s: &str) -> Result<String, std::string::FromUtf8Error> {
    let b = s.as_bytes();
    let hex = |c: u8| (c as char).to_digit(16).map(|d| d as u8);
    let mut out = Vec::with_capacity(b.len());
    let mut i = 0;
    while i < b.len() {
        if b[i] == b'%'
            && let (Some(hi), Some(lo)) = (
                b.get(i + 1).copied().and_then(hex),
                b.get(i + 2).copied().and_then(hex),
            )
        {
            out.push(hi << 4 | lo);
            i += 3;
        } else {
            out.push(b[i]);
            i += 1;
        }
    }
    String::from_utf8(out)
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Found by fuzzing (`corpus/regressions/gltf-glb-length-below-header` in sdf-fuzz): a
    /// GLB header with a total length under 12 bytes.
    #[test]
    fn glb_length_below_header_is_an_error() {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("short.glb");
        let mut bytes = b"glTF".to_vec();
        bytes.extend_from_slice(&2u32.to_le_bytes());
        bytes.extend_from_slice(&0u32.to_le_bytes());
        bytes.extend_from_slice(&[0; 20]);
        std::fs::write(&path, &bytes).unwrap();
        let e = open(&path, Access::Confined).err().expect("an error");
        assert!(e.to_string().contains("less than the header"), "{e}");
        std::fs::write(&path, b"glTF\x02\x00").unwrap();
        let e = open(&path, Access::Confined).err().expect("an error");
        assert!(e.to_string().contains("truncated"), "{e}");
    }
}
