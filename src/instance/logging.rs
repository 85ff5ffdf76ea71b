//! Messages to the importer's logger: categories, the debug-logging switch and
//! printf-safe text.

use std::fmt;

use crate::description::LOG_CATEGORIES;

use super::Status;

/// A log category; the names are those declared in `modelDescription.xml`
/// ([`LOG_CATEGORIES`], in that order).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Category {
    Events = 0,
    Warning = 1,
    Error = 2,
    StatusFatal = 3,
    Calls = 4,
}

impl Category {
    pub const ALL: [Category; 5] = [
        Category::Events,
        Category::Warning,
        Category::Error,
        Category::StatusFatal,
        Category::Calls,
    ];

    pub fn name(self) -> &'static str {
        LOG_CATEGORIES[self as usize].0
    }

    pub fn from_name(name: &str) -> Option<Category> {
        Self::ALL.into_iter().find(|c| c.name() == name)
    }

    const fn bit(self) -> u8 {
        1 << self as u8
    }
}

/// Where the instance's messages go: the importer's logger callback.
///
/// `message` is ready to be used as a printf format string: every `%` is
/// doubled, so importers that format it and importers that print it as it is
/// show the same text once formatted.
pub trait LogSink {
    fn log(&self, status: Status, category: &str, message: &str);
}

/// Makes `text` safe as a printf format string (`%` -> `%%`) and as a C
/// string (NUL -> `\0`).
pub fn printf_safe(text: &str) -> String {
    let mut out = String::with_capacity(text.len() + 8);
    for c in text.chars() {
        match c {
            '%' => out.push_str("%%"),
            '\0' => out.push_str("\\0"),
            c => out.push(c),
        }
    }
    out
}

/// The logger callback and which categories are switched on.
pub struct Log {
    sink: Box<dyn LogSink>,
    logging_on: bool,
    enabled: u8,
}

const ALL_CATEGORIES: u8 = (1 << Category::ALL.len()) - 1;

impl fmt::Debug for Log {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.debug_struct("Log")
            .field("logging_on", &self.logging_on)
            .field("enabled", &self.enabled)
            .finish_non_exhaustive()
    }
}

impl Log {
    /// `logging_on` as passed to `fmi2Instantiate` switches on every category.
    pub fn new(sink: Box<dyn LogSink>, logging_on: bool) -> Log {
        Log {
            sink,
            logging_on,
            enabled: ALL_CATEGORIES,
        }
    }

    /// Whether messages of `category` that are not errors are passed on.
    pub fn is_enabled(&self, category: Category) -> bool {
        self.logging_on && self.enabled & category.bit() != 0
    }

    /// `fmi2SetDebugLogging`: an empty list selects every category; an
    /// unknown name changes nothing and is reported.
    pub fn configure(&mut self, logging_on: bool, categories: &[&str]) -> Result<(), String> {
        let mut enabled = if categories.is_empty() {
            ALL_CATEGORIES
        } else {
            0
        };
        for name in categories {
            let category = Category::from_name(name).ok_or_else(|| {
                let known: Vec<&str> = LOG_CATEGORIES.iter().map(|(n, _)| *n).collect();
                format!(
                    "unknown log category \"{name}\" (the FMU has {})",
                    known.join(", ")
                )
            })?;
            enabled |= category.bit();
        }
        self.logging_on = logging_on;
        self.enabled = enabled;
        Ok(())
    }

    /// Sends `text`: errors and fatal errors always, anything else only when
    /// its category is switched on.
    pub fn message(&self, status: Status, category: Category, text: &str) {
        if status.is_failure() || self.is_enabled(category) {
            self.sink.log(status, category.name(), &printf_safe(text));
        }
    }

    /// Like [`Log::message`], formatting the text only when it is sent.
    pub fn message_with(&self, status: Status, category: Category, text: impl FnOnce() -> String) {
        if status.is_failure() || self.is_enabled(category) {
            self.sink
                .log(status, category.name(), &printf_safe(&text()));
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::instance::test_support::Lines;

    fn log(logging_on: bool) -> (Log, Lines) {
        let lines = Lines::default();
        (Log::new(lines.sink(), logging_on), lines)
    }

    #[test]
    fn category_names_follow_the_description() {
        let names: Vec<&str> = Category::ALL.iter().map(|c| c.name()).collect();
        assert_eq!(
            names,
            [
                "logEvents",
                "logWarning",
                "logError",
                "logStatusFatal",
                "logCalls"
            ]
        );
        assert_eq!(LOG_CATEGORIES.len(), Category::ALL.len());
    }

    #[test]
    fn percent_signs_are_doubled() {
        assert_eq!(printf_safe("50% of %s"), "50%% of %%s");
        assert_eq!(printf_safe("a\0b"), "a\\0b");
    }

    #[test]
    fn errors_are_logged_even_with_logging_off() {
        let (log, lines) = log(false);
        log.message(Status::Ok, Category::Events, "event");
        log.message(Status::Error, Category::Error, "bad 5%");
        let lines = lines.take();
        assert_eq!(lines.len(), 1);
        assert_eq!(lines[0].1, "logError");
        assert_eq!(lines[0].2, "bad 5%%");
    }

    #[test]
    fn selected_categories_only() {
        let (mut log, lines) = log(true);
        log.configure(true, &["logCalls"]).unwrap();
        log.message(Status::Ok, Category::Events, "event");
        log.message(Status::Ok, Category::Calls, "call");
        assert_eq!(lines.take().len(), 1);
        log.configure(true, &[]).unwrap();
        log.message(Status::Ok, Category::Events, "event");
        assert_eq!(lines.take().len(), 1);
    }

    #[test]
    fn unknown_category_changes_nothing() {
        let (mut log, _) = log(true);
        log.configure(true, &["logCalls"]).unwrap();
        let err = log
            .configure(false, &["logEvents", "logNonsense"])
            .unwrap_err();
        assert!(err.contains("logNonsense"), "{err}");
        assert!(log.is_enabled(Category::Calls));
        assert!(!log.is_enabled(Category::Events));
    }
}
