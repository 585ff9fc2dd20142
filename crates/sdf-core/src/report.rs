//! Reports for people: one line from an error and its causes, and the process's CPU time
//! for the timing figures of benches and traces.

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

/// CPU time (user + system) of the whole process so far, exited threads included, from
/// Linux's `/proc/self/stat` (10 ms ticks); `None` elsewhere. On a machine shared with
/// other jobs it compares runs where wall time cannot.
pub fn process_cpu_time() -> Option<std::time::Duration> {
    let stat = std::fs::read_to_string("/proc/self/stat").ok()?;
    // Fields after the command name (in parentheses, and it may hold spaces): utime and
    // stime are fields 14 and 15 of the file, the 12th and 13th after the name.
    let rest = stat.rsplit_once(')')?.1;
    let f: Vec<&str> = rest.split_whitespace().collect();
    let ticks = f.get(11)?.parse::<u64>().ok()? + f.get(12)?.parse::<u64>().ok()?;
    Some(std::time::Duration::from_millis(ticks * 10))
}
