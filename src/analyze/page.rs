//! The analysis report page (`report.html`): one section per analysis, offline, no scripts.

use crate::report::page::{esc, head};

/// The whole page for `scenario` from the analyses' HTML sections, in order.
pub fn report_html(scenario: &str, sections: &[String]) -> String {
    let mut h = head(&format!("quadctl analyze: {scenario}"));
    h.push_str(&format!(
        "<h1>Robustness of the controllers of {}</h1>\n",
        esc(scenario)
    ));
    for s in sections {
        h.push_str(s);
        h.push('\n');
    }
    h.push_str("</body></html>\n");
    h
}
