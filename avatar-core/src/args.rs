//! A minimal `--key value` / `--flag` reader, so the processes need no argument-parsing crate.

/// Why the command line was rejected; names the option.
#[derive(Debug, Clone, PartialEq)]
pub struct ArgError(pub String);

impl core::fmt::Display for ArgError {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        f.write_str(&self.0)
    }
}

impl std::error::Error for ArgError {}

/// Lets a command's `fn run() -> Result<(), String>` use `?` on argument errors.
impl From<ArgError> for String {
    fn from(e: ArgError) -> String {
        e.0
    }
}

/// The remaining arguments of a command, consumed option by option.
#[derive(Debug)]
pub struct Args {
    rest: Vec<String>,
}

impl Args {
    /// Wraps an argument list (without the program name).
    pub fn new(args: impl IntoIterator<Item = String>) -> Self {
        Self { rest: args.into_iter().collect() }
    }

    /// Takes `--name VALUE` (or `--name=VALUE`) once, if present.
    pub fn value(&mut self, name: &str) -> Result<Option<String>, ArgError> {
        let flag = format!("--{name}");
        let prefix = format!("--{name}=");
        if let Some(i) = self.rest.iter().position(|a| a.starts_with(&prefix)) {
            return Ok(Some(self.rest.remove(i)[prefix.len()..].to_string()));
        }
        match self.rest.iter().position(|a| *a == flag) {
            None => Ok(None),
            Some(i) if i + 1 < self.rest.len() => {
                self.rest.remove(i);
                Ok(Some(self.rest.remove(i)))
            }
            Some(_) => Err(ArgError(format!("{flag} needs a value"))),
        }
    }

    /// Takes every `--name VALUE` (repeatable options).
    pub fn values(&mut self, name: &str) -> Result<Vec<String>, ArgError> {
        let mut out = Vec::new();
        while let Some(v) = self.value(name)? {
            out.push(v);
        }
        Ok(out)
    }

    /// Takes `--name VALUE` and parses it.
    pub fn parsed<T: core::str::FromStr>(&mut self, name: &str) -> Result<Option<T>, ArgError>
    where
        T::Err: core::fmt::Display,
    {
        match self.value(name)? {
            None => Ok(None),
            Some(v) => v.parse().map(Some).map_err(|e| ArgError(format!("--{name} {v}: {e}"))),
        }
    }

    /// Takes a `--name` flag; true if it was there.
    pub fn flag(&mut self, name: &str) -> bool {
        let flag = format!("--{name}");
        match self.rest.iter().position(|a| *a == flag) {
            Some(i) => {
                self.rest.remove(i);
                true
            }
            None => false,
        }
    }

    /// Takes the next positional argument.
    pub fn positional(&mut self) -> Option<String> {
        let i = self.rest.iter().position(|a| !a.starts_with("--"))?;
        Some(self.rest.remove(i))
    }

    /// Takes `--config FILE`, defaulting to the repository's `config/avatar.toml`.
    pub fn config_path(&mut self) -> Result<std::path::PathBuf, ArgError> {
        Ok(self.value("config")?.map(std::path::PathBuf::from).unwrap_or_else(crate::config::Config::default_path))
    }

    /// Takes `--run-id ID`, else the environment variable `env` (how the supervisor hands a child
    /// its run), else `None`.
    pub fn run_id(&mut self, env: &str) -> Result<Option<String>, ArgError> {
        Ok(self.value("run-id")?.or_else(|| std::env::var(env).ok()))
    }

    /// Takes `--name S` as a positive, finite number of seconds.
    pub fn seconds(&mut self, name: &str) -> Result<Option<f64>, ArgError> {
        match self.parsed::<f64>(name)? {
            Some(d) if !(d.is_finite() && d > 0.0) => {
                Err(ArgError(format!("--{name} {d}: must be a positive number of seconds")))
            }
            d => Ok(d),
        }
    }

    /// Fails, naming them, if any arguments were not consumed.
    pub fn finish(self) -> Result<(), ArgError> {
        if self.rest.is_empty() {
            Ok(())
        } else {
            Err(ArgError(format!("unexpected argument(s): {}", self.rest.join(" "))))
        }
    }
}

/// Parses `a,b,c` into floats, naming the option and the element at fault.
pub fn float_list(name: &str, text: &str) -> Result<Vec<f64>, ArgError> {
    text.split(',')
        .enumerate()
        .map(|(i, t)| {
            let v: f64 =
                t.trim().parse().map_err(|_| ArgError(format!("--{name}: element {i} '{t}' is not a number")))?;
            if v.is_finite() { Ok(v) } else { Err(ArgError(format!("--{name}: element {i} is not finite"))) }
        })
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    fn a(s: &str) -> Args {
        Args::new(s.split_whitespace().map(String::from))
    }

    #[test]
    fn values_flags_and_leftovers() {
        let mut x = a("run --out d --mode=realtime --package-path p1 --quiet --package-path p2");
        assert_eq!(x.positional().as_deref(), Some("run"));
        assert_eq!(x.value("out").unwrap().as_deref(), Some("d"));
        assert_eq!(x.value("mode").unwrap().as_deref(), Some("realtime"));
        assert_eq!(x.values("package-path").unwrap(), ["p1", "p2"]);
        assert!(x.flag("quiet"));
        assert!(x.finish().is_ok());
        let mut x = a("--out");
        assert!(x.value("out").unwrap_err().0.contains("--out"));
        let x = a("--bogus 1");
        assert!(x.finish().unwrap_err().0.contains("--bogus"));
        let mut x = a("--duration-s -3");
        assert!(x.seconds("duration-s").unwrap_err().0.contains("--duration-s -3"));
        let mut x = a("--duration-s 2.5 --run-id r1");
        assert_eq!(x.seconds("duration-s").unwrap(), Some(2.5));
        assert_eq!(x.run_id("AVATAR_TEST_UNSET_VARIABLE").unwrap().as_deref(), Some("r1"));
        assert_eq!(a("").run_id("AVATAR_TEST_UNSET_VARIABLE").unwrap(), None);
        assert!(a("").config_path().unwrap().ends_with("config/avatar.toml"));
        assert_eq!(float_list("q", "1, 2.5,-3").unwrap(), [1.0, 2.5, -3.0]);
        assert!(float_list("q", "1,x").unwrap_err().0.contains("element 1"));
        assert!(float_list("q", "1,NaN").unwrap_err().0.contains("not finite"));
    }
}
