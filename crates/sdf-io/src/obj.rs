//! A check of OBJ face indices before `tobj` sees them.

/// Checks that every index of every `f` and `l` statement of an OBJ file lies within the
/// positions, texture coordinates or normals it can refer to: a relative (negative) index
/// within those given before it, an absolute one within those in the file. `tobj` turns an
/// index beyond them into a huge `usize` and multiplies it unchecked (a panic with overflow
/// checks on, a wrapped index otherwise). Text `tobj` cannot parse is left for it to refuse.
pub fn check_obj_indices(bytes: &[u8]) -> std::result::Result<(), String> {
    let Ok(text) = std::str::from_utf8(bytes) else {
        return Ok(());
    };
    const KINDS: [&str; 3] = ["vertex position", "texture coordinate", "normal"];
    let mut total = [0u64; 3];
    for line in text.lines() {
        match line.split_whitespace().next() {
            Some("v") => total[0] += 1,
            Some("vt") => total[1] += 1,
            Some("vn") => total[2] += 1,
            _ => {}
        }
    }
    let mut seen = [0u64; 3];
    for (number, line) in text.lines().enumerate() {
        let mut words = line.split_whitespace();
        match words.next() {
            Some("v") => seen[0] += 1,
            Some("vt") => seen[1] += 1,
            Some("vn") => seen[2] += 1,
            Some("f") | Some("l") => {
                for word in words {
                    for (kind, part) in word.split('/').take(3).enumerate() {
                        let Ok(x) = part.parse::<i64>() else {
                            continue;
                        };
                        let in_range = if x < 0 {
                            x.unsigned_abs() <= seen[kind]
                        } else {
                            x.unsigned_abs() <= total[kind]
                        };
                        if !in_range {
                            let (have, given) = if x < 0 {
                                (seen[kind], " before it")
                            } else {
                                (total[kind], "")
                            };
                            return Err(format!(
                                "line {}: {} index {x} is out of range ({have} given{given})",
                                number + 1,
                                KINDS[kind],
                            ));
                        }
                    }
                }
            }
            _ => {}
        }
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::check_obj_indices;

    #[test]
    fn indices_in_range_pass() {
        let obj = b"v 0 0 0\nv 1 0 0\nv 0 1 0\nvt 0 0\nf 1/1 2/-1 -1/1\nf 1//x 2 3\n";
        assert_eq!(check_obj_indices(obj), Ok(()));
        // Forward references are resolved by tobj at the end, so they pass too.
        assert_eq!(
            check_obj_indices(b"f 1 2 3\nv 0 0 0\nv 1 0 0\nv 0 1 0\n"),
            Ok(())
        );
    }

    /// Found by fuzzing (`corpus/regressions/obj-texcoord-index-before-first` in sdf-fuzz).
    #[test]
    fn indices_out_of_range_are_refused() {
        let e = check_obj_indices(b"v 0 0 0\nvt 0 0\nf 1/-31 1 1\n").unwrap_err();
        assert!(e.contains("texture coordinate index -31"), "{e}");
        let e =
            check_obj_indices(b"v 0 0 0\nvn 0 0 1\nf 1//4611686018427387904 1 1\n").unwrap_err();
        assert!(e.contains("normal index"), "{e}");
        let e = check_obj_indices(b"v 0 0 0\nf -2 1 1\n").unwrap_err();
        assert!(e.contains("vertex position index -2"), "{e}");
    }
}
