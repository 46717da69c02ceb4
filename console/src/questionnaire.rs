//! The questionnaire the page shows after a drawing (`console --questionnaire FILE`, `avatar
//! study human`): its items, the answers' check, and the file they are kept in.
//!
//! The file is JSON: `{"title": "...", "items": [{"id": "mental_demand", "text": "...", "min": 1,
//! "max": 10, "step": 1, "low": "bad", "high": "good"}, ...]}`. The page shows every item as a row
//! of choices from `min` to `max` in `step`s with its two anchors; the answers come back as
//! `{"t": "answers", "a": {"mental_demand": 7, ...}}`, are checked here (every item answered, once,
//! with one of its choices, nothing else) and written to `questionnaire.json` in the run folder
//! (a temporary file renamed, so a reader never sees half of it).

use std::path::{Path, PathBuf};

use serde::{Deserialize, Serialize};
use serde_json::{Map, Value};

/// One item: a question and its scale.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Item {
    /// The key of its answer (`[a-z0-9_]`).
    pub id: String,
    /// The question as the page shows it.
    pub text: String,
    /// The scale: `min`, `min + step`, ..., `max`.
    pub min: i64,
    pub max: i64,
    pub step: i64,
    /// What the ends of the scale mean (`min`, `max`).
    pub low: String,
    pub high: String,
}

/// A questionnaire.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Questionnaire {
    /// The heading the page shows above it.
    pub title: String,
    pub items: Vec<Item>,
}

impl Questionnaire {
    /// Reads and checks `path`.
    ///
    /// # Errors
    ///
    /// The file and what is wrong: unreadable, not this JSON, no item, an item whose id is not
    /// `[a-z0-9_]+` or repeats, or whose scale is empty.
    pub fn load(path: &Path) -> Result<Self, String> {
        let at = |e: &dyn std::fmt::Display| format!("--questionnaire {}: {e}", path.display());
        let text = std::fs::read_to_string(path).map_err(|e| at(&e))?;
        let q: Self = serde_json::from_str(&text).map_err(|e| at(&e))?;
        if q.items.is_empty() {
            return Err(at(&"no items"));
        }
        for (i, item) in q.items.iter().enumerate() {
            if item.id.is_empty() || !item.id.bytes().all(|b| b.is_ascii_lowercase() || b.is_ascii_digit() || b == b'_')
            {
                return Err(at(&format!("item {}: id '{}' is not [a-z0-9_]+", i + 1, item.id)));
            }
            if q.items[..i].iter().any(|o| o.id == item.id) {
                return Err(at(&format!("item {}: id '{}' is used twice", i + 1, item.id)));
            }
            if item.step <= 0 || item.max <= item.min || (item.max - item.min) % item.step != 0 {
                return Err(at(&format!(
                    "item '{}': the scale {}..={} in steps of {} is empty or uneven",
                    item.id, item.min, item.max, item.step
                )));
            }
        }
        Ok(q)
    }

    /// Checks a page's answers: every item once, with one of its choices, and nothing else.
    ///
    /// # Errors
    ///
    /// What is wrong, naming the item.
    pub fn check(&self, answers: &Map<String, Value>) -> Result<Vec<(String, i64)>, String> {
        if let Some(k) = answers.keys().find(|k| !self.items.iter().any(|i| &i.id == *k)) {
            return Err(format!("'{k}' is not an item of this questionnaire"));
        }
        self.items
            .iter()
            .map(|item| {
                let v = answers.get(&item.id).ok_or_else(|| format!("'{}' is not answered", item.id))?;
                let n = v.as_i64().ok_or_else(|| format!("'{}': {v} is not a whole number", item.id))?;
                if n < item.min || n > item.max || (n - item.min) % item.step != 0 {
                    return Err(format!(
                        "'{}': {n} is not one of {}..={} in steps of {}",
                        item.id, item.min, item.max, item.step
                    ));
                }
                Ok((item.id.clone(), n))
            })
            .collect()
    }
}

/// Writes the checked answers of page `client` as `dir/questionnaire.json`; its path.
///
/// # Errors
///
/// The file and the error.
pub fn save(dir: &Path, q: &Questionnaire, answers: &[(String, i64)], client: u32) -> Result<PathBuf, String> {
    let path = dir.join("questionnaire.json");
    let body = serde_json::json!({
        "title": q.title,
        "items": q.items,
        "answers": answers.iter().map(|(k, v)| (k.clone(), Value::from(*v))).collect::<Map<String, Value>>(),
        "client": client,
    });
    let text = serde_json::to_string_pretty(&body).map_err(|e| e.to_string())?;
    avatar_core::whole_file::write(&path, text.as_bytes()).map_err(|e| format!("writing {}: {e}", path.display()))?;
    Ok(path)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn q() -> Questionnaire {
        let item = |id: &str| Item {
            id: id.into(),
            text: format!("{id}?"),
            min: 1,
            max: 10,
            step: 1,
            low: "bad".into(),
            high: "good".into(),
        };
        Questionnaire { title: "After the condition".into(), items: vec![item("mental_demand"), item("overall")] }
    }

    fn answers(v: serde_json::Value) -> Map<String, Value> {
        v.as_object().unwrap().clone()
    }

    #[test]
    fn answers_are_checked_item_by_item_and_saved_whole() {
        let q = q();
        let ok = q.check(&answers(serde_json::json!({"overall": 10, "mental_demand": 1}))).unwrap();
        assert_eq!(ok, vec![("mental_demand".to_string(), 1), ("overall".to_string(), 10)]);
        for (bad, says) in [
            (serde_json::json!({"overall": 10}), "'mental_demand' is not answered"),
            (serde_json::json!({"overall": 11, "mental_demand": 1}), "'overall': 11 is not one of 1..=10"),
            (serde_json::json!({"overall": 2.5, "mental_demand": 1}), "is not a whole number"),
            (serde_json::json!({"overall": 2, "mental_demand": 1, "x": 3}), "'x' is not an item"),
        ] {
            let e = q.check(&answers(bad)).unwrap_err();
            assert!(e.contains(says), "{e}");
        }
        let dir = std::env::temp_dir().join(format!("console-q-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let p = save(&dir, &q, &ok, 3).unwrap();
        let back: Value = serde_json::from_str(&std::fs::read_to_string(p).unwrap()).unwrap();
        assert_eq!(back["answers"]["overall"], 10);
        assert!(!avatar_core::whole_file::temporary(&dir.join("questionnaire.json")).exists());
    }

    #[test]
    fn a_malformed_questionnaire_is_refused_by_name() {
        let dir = std::env::temp_dir().join(format!("console-qf-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let p = dir.join("q.json");
        let mut bad = q();
        bad.items[1].id = "mental_demand".into();
        std::fs::write(&p, serde_json::to_string(&bad).unwrap()).unwrap();
        assert!(Questionnaire::load(&p).unwrap_err().contains("used twice"));
        let mut bad = q();
        bad.items[0].step = 4;
        std::fs::write(&p, serde_json::to_string(&bad).unwrap()).unwrap();
        assert!(Questionnaire::load(&p).unwrap_err().contains("uneven"));
        std::fs::write(&p, "{\"title\": \"x\", \"items\": []}").unwrap();
        assert!(Questionnaire::load(&p).unwrap_err().contains("no items"));
        std::fs::write(&p, serde_json::to_string(&q()).unwrap()).unwrap();
        assert_eq!(Questionnaire::load(&p).unwrap(), q());
    }
}
