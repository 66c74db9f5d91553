//! How a `swarm` command fails: a [`Kind`] that gives the exit code, and the error itself with
//! its chain of sources (printed on one line, outermost first).

use std::fmt;

/// What went wrong, as far as the exit code is concerned.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Kind {
    /// Bad input (flag, scenario file, output directory, run directory): exit 2.
    Input,
    /// The run itself failed or diverged, or the machine refused (I/O): exit 1.
    Run,
    /// Ctrl-C: exit 130.
    Interrupted,
}

impl Kind {
    /// The process exit code of a command that failed this way.
    pub const fn exit_code(self) -> u8 {
        match self {
            Kind::Input => 2,
            Kind::Run => 1,
            Kind::Interrupted => 130,
        }
    }
}

/// A failed command: its kind and the error, sources kept.
#[derive(Debug)]
pub struct Failure {
    pub kind: Kind,
    error: anyhow::Error,
}

impl Failure {
    pub fn new(kind: Kind, error: impl Into<anyhow::Error>) -> Self {
        Self {
            kind,
            error: error.into(),
        }
    }

    /// Bad input described by `msg` (no underlying error).
    pub fn input(msg: impl fmt::Display + fmt::Debug + Send + Sync + 'static) -> Self {
        Self::new(Kind::Input, anyhow::Error::msg(msg))
    }

    /// A failed run described by `msg` (no underlying error).
    pub fn run(msg: impl fmt::Display + fmt::Debug + Send + Sync + 'static) -> Self {
        Self::new(Kind::Run, anyhow::Error::msg(msg))
    }

    /// Ctrl-C, with what was under way.
    pub fn interrupted(msg: impl fmt::Display + fmt::Debug + Send + Sync + 'static) -> Self {
        Self::new(Kind::Interrupted, anyhow::Error::msg(msg))
    }

    /// The same failure with `what` (a file, a process, a phase) in front of it.
    pub fn context(self, what: impl fmt::Display + Send + Sync + 'static) -> Self {
        Self {
            kind: self.kind,
            error: self.error.context(what),
        }
    }

    pub fn is_input(&self) -> bool {
        self.kind == Kind::Input
    }

    pub fn is_interrupted(&self) -> bool {
        self.kind == Kind::Interrupted
    }

    /// The underlying error, for callers that look for a typed cause.
    pub fn error(&self) -> &anyhow::Error {
        &self.error
    }
}

/// One line: the outermost description, then each source after a colon.
impl fmt::Display for Failure {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "{:#}", self.error)
    }
}

impl From<dstc_core::scenario::ScenarioError> for Failure {
    fn from(e: dstc_core::scenario::ScenarioError) -> Self {
        Failure::new(Kind::Input, e)
    }
}

/// `e` and its sources on one line, outermost first (as a [`Failure`] prints), for errors that
/// are reported rather than returned.
pub fn one_line(e: impl std::error::Error + Send + Sync + 'static) -> String {
    format!("{:#}", anyhow::Error::new(e))
}

/// Classifies a fallible result's error, keeping it as the source, optionally with context.
pub trait ResultExt<T> {
    /// The error is bad input.
    fn or_input(self) -> Result<T, Failure>;
    /// The error fails the run.
    fn or_run(self) -> Result<T, Failure>;
    /// The error is bad input, described by `what` (e.g. the file it was read from).
    fn input_context<C: fmt::Display + Send + Sync + 'static>(self, what: impl FnOnce() -> C) -> Result<T, Failure>;
    /// The error fails the run, described by `what` (e.g. the file or process involved).
    fn run_context<C: fmt::Display + Send + Sync + 'static>(self, what: impl FnOnce() -> C) -> Result<T, Failure>;
}

impl<T, E: Into<anyhow::Error>> ResultExt<T> for Result<T, E> {
    fn or_input(self) -> Result<T, Failure> {
        self.map_err(|e| Failure::new(Kind::Input, e))
    }

    fn or_run(self) -> Result<T, Failure> {
        self.map_err(|e| Failure::new(Kind::Run, e))
    }

    fn input_context<C: fmt::Display + Send + Sync + 'static>(self, what: impl FnOnce() -> C) -> Result<T, Failure> {
        self.map_err(|e| Failure::new(Kind::Input, e.into().context(what())))
    }

    fn run_context<C: fmt::Display + Send + Sync + 'static>(self, what: impl FnOnce() -> C) -> Result<T, Failure> {
        self.map_err(|e| Failure::new(Kind::Run, e.into().context(what())))
    }
}

/// The message of `r`'s failure if it is bad input (for tests that check what the user is told).
#[cfg(test)]
pub fn input_message<T>(r: Result<T, Failure>) -> Option<String> {
    r.err().filter(Failure::is_input).map(|f| f.to_string())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_chain_prints_on_one_line_outermost_first() {
        let io = std::io::Error::new(std::io::ErrorKind::NotFound, "no such file");
        let f = Err::<(), _>(io)
            .input_context(|| "reading runs/x/summary.json")
            .unwrap_err();
        assert_eq!(f.to_string(), "reading runs/x/summary.json: no such file");
        assert_eq!(f.kind.exit_code(), 2);
    }

    #[test]
    fn one_line_keeps_the_source() {
        let e = dstc_transport::TransportError::Send {
            service: "run/states".into(),
            source: "buffer full".into(),
        };
        assert_eq!(one_line(e), "sending on service \"run/states\" failed: buffer full");
    }

    #[test]
    fn each_kind_has_its_exit_code() {
        assert_eq!(Failure::run("x").kind.exit_code(), 1);
        assert_eq!(Failure::interrupted("x").kind.exit_code(), 130);
        assert!(Failure::input("x").context("y").is_input());
    }
}
