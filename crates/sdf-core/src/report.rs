//! Error messages for people: one line from an error and its causes.

/// `error` and its causes as one line, `a: b: c`, leaving out a cause whose text the line
/// already holds: many errors print their source in their own message as well as returning it,
/// which would otherwise say everything twice.
///
/// ```
/// let inner = std::io::Error::other("disk full");
/// let outer = std::io::Error::other(inner); // prints "disk full" and has it as its source
/// assert_eq!(sdf_core::report::one_line(&outer), "disk full");
/// ```
pub fn one_line(error: &(dyn std::error::Error + 'static)) -> String {
    let mut line = String::new();
    let mut cause = Some(error);
    while let Some(e) = cause {
        let text = e.to_string();
        if !line.contains(&text) {
            if !line.is_empty() {
                line.push_str(": ");
            }
            line.push_str(&text);
        }
        cause = e.source();
    }
    line
}
