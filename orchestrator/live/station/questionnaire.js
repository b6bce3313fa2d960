// The study's questionnaire after a trial (lvca study, docs/study.md): it listens for the
// "lvca-ended" event that live.js dispatches when a run ends.
