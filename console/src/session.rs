//! Who may draw: the session token, the one driver at a time, and the refused input.
//!
//! `avatar console` makes a random token and prints the page's URL with it. A page that connects
//! with the token is a *holder*: the first holder drives (draws, steers the camera, finishes the
//! drawing); any other holder watches until the driver leaves, then the holder connected longest
//! takes over. On a loopback address a page without the token may watch, read-only; on any other
//! address it is refused before the WebSocket opens. Input from a page that may not draw is
//! refused, answered, and counted by reason.

use std::collections::BTreeMap;

/// What a connected page may do.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Role {
    /// Draws and steers.
    Driver,
    /// Holds the token and watches while another page drives.
    Holder,
    /// No token: watches, read-only.
    Viewer,
}

impl Role {
    /// As the page reads it.
    pub fn as_str(self) -> &'static str {
        match self {
            Self::Driver => "driver",
            Self::Holder => "holder",
            Self::Viewer => "viewer",
        }
    }
}

/// Why input was refused.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Refusal {
    /// The page has no (or a wrong) token.
    NoToken,
    /// The page holds the token but another page drives.
    NotDriver,
}

impl Refusal {
    /// As the page shows it.
    pub fn as_str(self) -> &'static str {
        match self {
            Self::NoToken => "this page has no session token: it watches read-only",
            Self::NotDriver => "another page is drawing: this one watches until it leaves",
        }
    }
}

/// Input refused so far, by reason, and malformed messages.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, serde::Serialize, serde::Deserialize)]
pub struct Refused {
    pub no_token: u64,
    pub not_driver: u64,
    pub malformed: u64,
    /// Connections turned away before the WebSocket opened (no token on a non-loopback address).
    pub connections: u64,
}

/// The session's pages.
#[derive(Debug)]
pub struct Sessions {
    token: String,
    token_required: bool,
    /// Connection number -> whether it holds the token (ordered by connection time).
    pages: BTreeMap<u32, bool>,
    driver: Option<u32>,
    next: u32,
    /// Pages that ever connected, and the most at once.
    pub connected: u64,
    pub most_at_once: usize,
    pub refused: Refused,
}

impl Sessions {
    /// A session with `token`; `token_required` (a non-loopback address) turns away pages
    /// without it.
    pub fn new(token: String, token_required: bool) -> Self {
        Self {
            token,
            token_required,
            pages: BTreeMap::new(),
            driver: None,
            next: 1,
            connected: 0,
            most_at_once: 0,
            refused: Refused::default(),
        }
    }

    /// Whether `given` is the token (compared without stopping at the first difference).
    pub fn is_token(&self, given: Option<&str>) -> bool {
        let Some(g) = given else { return false };
        let (a, b) = (g.as_bytes(), self.token.as_bytes());
        a.len() == b.len() && a.iter().zip(b).fold(0u8, |d, (x, y)| d | (x ^ y)) == 0
    }

    /// Whether the page itself may load with `token` (on a non-loopback address only with the
    /// token; a load turned away is counted with the connections).
    pub fn may_load(&mut self, token: Option<&str>) -> bool {
        let ok = !self.token_required || self.is_token(token);
        if !ok {
            self.refused.connections += 1;
        }
        ok
    }

    /// A page connects with `token`: its number and role, or `None` if it is turned away.
    pub fn admit(&mut self, token: Option<&str>) -> Option<(u32, Role)> {
        if !self.may_load(token) {
            return None;
        }
        let holder = self.is_token(token);
        let id = self.next;
        self.next += 1;
        self.pages.insert(id, holder);
        self.connected += 1;
        self.most_at_once = self.most_at_once.max(self.pages.len());
        if holder && self.driver.is_none() {
            self.driver = Some(id);
        }
        Some((id, self.role(id)))
    }

    /// The role of page `id` now.
    pub fn role(&self, id: u32) -> Role {
        match self.pages.get(&id) {
            _ if self.driver == Some(id) => Role::Driver,
            Some(true) => Role::Holder,
            _ => Role::Viewer,
        }
    }

    /// Page `id` left; the new driver, if the driver left and another holder is connected.
    pub fn leave(&mut self, id: u32) -> Option<u32> {
        self.pages.remove(&id);
        if self.driver != Some(id) {
            return None;
        }
        self.driver = self.pages.iter().find(|(_, holder)| **holder).map(|(id, _)| *id);
        self.driver
    }

    /// Whether page `id` may draw or steer now; a refusal is counted.
    pub fn may_drive(&mut self, id: u32) -> Result<(), Refusal> {
        match self.role(id) {
            Role::Driver => Ok(()),
            Role::Holder => {
                self.refused.not_driver += 1;
                Err(Refusal::NotDriver)
            }
            Role::Viewer => {
                self.refused.no_token += 1;
                Err(Refusal::NoToken)
            }
        }
    }

    /// The driver's page, if one is connected.
    pub fn driver(&self) -> Option<u32> {
        self.driver
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_first_holder_drives_others_watch_and_the_longest_connected_holder_takes_over() {
        let mut s = Sessions::new("abc".into(), false);
        let (a, ra) = s.admit(Some("abc")).unwrap();
        let (v, rv) = s.admit(None).unwrap();
        let (b, rb) = s.admit(Some("abc")).unwrap();
        let (c, _) = s.admit(Some("abc")).unwrap();
        let (w, rw) = s.admit(Some("abd")).unwrap();
        assert_eq!((ra, rv, rb, rw), (Role::Driver, Role::Viewer, Role::Holder, Role::Viewer));
        assert_eq!(s.may_drive(a), Ok(()));
        assert_eq!(s.may_drive(b), Err(Refusal::NotDriver));
        assert_eq!(s.may_drive(v), Err(Refusal::NoToken));
        assert_eq!(s.may_drive(w), Err(Refusal::NoToken));
        assert_eq!(s.refused, Refused { no_token: 2, not_driver: 1, malformed: 0, connections: 0 });
        assert_eq!(s.leave(v), None, "a viewer leaving changes nothing");
        assert_eq!(s.leave(a), Some(b));
        assert_eq!((s.role(b), s.role(c)), (Role::Driver, Role::Holder));
        assert_eq!(s.leave(b), Some(c));
        assert_eq!(s.leave(c), None);
        assert_eq!(s.driver(), None);
        assert_eq!((s.connected, s.most_at_once), (5, 5));
    }

    #[test]
    fn a_required_token_turns_away_pages_without_it() {
        let mut s = Sessions::new("secret".into(), true);
        assert_eq!(s.admit(None), None);
        assert_eq!(s.admit(Some("secreT")), None);
        assert_eq!(s.refused.connections, 2);
        assert_eq!(s.admit(Some("secret")).map(|(_, r)| r), Some(Role::Driver));
        assert!(!s.may_load(None) && !s.may_load(Some("secrets")) && s.may_load(Some("secret")));
        assert_eq!(s.refused.connections, 4);
        let mut open = Sessions::new("secret".into(), false);
        assert!(open.may_load(None), "on loopback anyone may load the page and watch");
    }
}
