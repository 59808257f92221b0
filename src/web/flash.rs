//! One-shot messages ("Your password has been changed."): kept in the session for the next page,
//! or sent at once to the page's message area (htmx). Their HTML is `templates/flash.html`, the
//! message area `templates/messages.html`.

use askama::Template;
use serde::{Deserialize, Serialize};
use tower_sessions::Session;

/// Session key of the pending message.
const FLASH: &str = "flash";

/// A message for the user.
#[derive(Clone, Debug, Serialize, Deserialize, Template)]
#[template(path = "flash.html")]
pub struct Flash {
    /// `ok`, `warn` or `error` (the CSS class; errors are announced at once).
    pub kind: String,
    /// The text.
    pub text: String,
}

impl Flash {
    /// A message of `kind`.
    pub fn new(kind: &str, text: impl Into<String>) -> Flash {
        Flash {
            kind: kind.to_owned(),
            text: text.into(),
        }
    }

    /// An error message.
    pub fn error(text: impl Into<String>) -> Flash {
        Flash::new("error", text)
    }

    /// The message area holding this message, to send along with an htmx fragment: htmx swaps it
    /// in place of the page's message area (out of band).
    pub fn out_of_band(&self) -> Result<String, askama::Error> {
        MessageArea {
            flash: Some(self),
            out_of_band: true,
        }
        .render()
    }
}

/// The page's message area (`id="messages"`), where messages and htmx errors appear.
#[derive(Template)]
#[template(path = "messages.html")]
pub struct MessageArea<'a> {
    /// The message shown, if any.
    pub flash: Option<&'a Flash>,
    /// Replaces the page's area when sent with an htmx fragment.
    pub out_of_band: bool,
}

/// Stores a message of `kind` for the next page.
pub async fn set_flash(
    session: &Session,
    kind: &str,
    text: impl Into<String>,
) -> Result<(), tower_sessions::session::Error> {
    session.insert(FLASH, Flash::new(kind, text)).await
}

/// Takes the pending message out of the session.
pub async fn take_flash(
    session: &Session,
) -> Result<Option<Flash>, tower_sessions::session::Error> {
    session.remove::<Flash>(FLASH).await
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn messages_are_escaped_and_errors_announced() {
        let ok = Flash::new("ok", "Patient <b>&</b> saved.")
            .render()
            .unwrap();
        assert_eq!(
            ok,
            "<p class=\"flash ok\">Patient &#60;b&#62;&#38;&#60;/b&#62; saved.</p>"
        );
        let err = Flash::error("No.").render().unwrap();
        assert_eq!(err, "<p class=\"flash error\" role=\"alert\">No.</p>");
    }

    #[test]
    fn the_out_of_band_area_replaces_the_pages() {
        let html = Flash::new("ok", "Done.").out_of_band().unwrap();
        assert_eq!(
            html,
            "<div id=\"messages\" class=\"messages\" aria-live=\"polite\" hx-swap-oob=\"true\"><p class=\"flash ok\">Done.</p></div>"
        );
        let empty = MessageArea {
            flash: None,
            out_of_band: false,
        }
        .render()
        .unwrap();
        assert_eq!(
            empty,
            "<div id=\"messages\" class=\"messages\" aria-live=\"polite\"></div>"
        );
    }
}
