"""The live web GUI of `lab gui` (viser): a person composes two to six skills (`--tasks`) by
hand and watches.

Its files, each importing only those below it:

    server.py             LiveGui: a Session served by a Page, and the loop thread between them
    page.py               Page: the viser controls (one builder per panel) and `show`
    bandit_view.py        BanditView: the Bandit mode tab's controls and a run drawn
    texts.py              what the page writes (markdown), for two skills' w or more's vector;
                          the Help panel
    downloads.py          what the page downloads to the browser: mu(w), the maps, a run, a state
    pictures.py           the value maps and their colour bar, HOO's tree, the arms' counts; the
                          3-D Board
    session.py            Session: the panels joined, requests routed, background work taken in
    skills_panel.py       Skills: other skills loaded in the background
    weights_panel.py      Manual weights: two skills' w, or a weight per skill (on the simplex),
                          and tau
    preferences_panel.py  Preferences: object values, step cost, the oracle's mu and w*
    context_panel.py      Context: x, the hidden seed, a contextual bandit's weight and w*(x)
    watch_panel.py        Watch: the composed agent playing greedy on Eq. 9
    bandit_panel.py       Bandit mode: Algorithm 1 started, paused and stopped from the page
    state.py              SessionState: the state the panels share, declared in one place
    fields.py             the page's typed numbers read on the server: accepted or refused
    background_run.py     BackgroundRun: a run of Algorithm 1 in its own thread; RunView
    mailbox.py            Mailbox: the newest request under each key, from viser's threads
    guard.py              Guard: the page's token, Origin and Host checked on every connection,
                          hooked into viser's websockets server (`guarded_viser_server`)

The command itself, its settings and what it prints, is `lab.commands.gui`.
"""
