//! Evaluations as clinical records: what leaves the server as files (CSV export) and what the
//! records pages compute from them.
//!
//! - [`csv`]: RFC 4180 writing with spreadsheet formulas neutralised;
//! - [`export`]: the columns of the evaluation export and one row per evaluation;
//! - [`reference`](mod@reference): normal and functional ranges and the minimal detectable change, cited;
//! - [`history`]: a patient's series, changes and limb-to-limb percentages;
//! - [`chart`]: the trend chart as SVG;
//! - [`quality`]: an evaluation's quality marks in a clinician's words, with doubt marks;
//! - [`report`]: the printed report's lines (maximum, % of target, reference ranges);
//! - [`session`]: a DBS session's trials ranked, and improvement against amplitude;
//! - [`research`]: the administrators' pseudonymised archive with raw logs and a dictionary.

pub mod chart;
pub mod csv;
pub mod export;
pub mod history;
pub mod quality;
pub mod reference;
pub mod report;
pub mod research;
pub mod session;
