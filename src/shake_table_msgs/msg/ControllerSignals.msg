# The names of the controller's diagnostics (ControllerCommand.diagnostics), published once per run, latched, by
# the controller node (/controller/signals) as soon as it knows them: a built-in before the run, a controller of
# the contract at its first answer that names them. Recorded in the bag; analyze draws each; a plant limit may
# name one (table_plant's limit_nonlinear_signal guards NSBC's).

uint32 run                  # run tag: CRC-32 of the run id
string controller           # the controller (ibc, nsbc, a registered name, a file)
string[] names              # the diagnostics, in the order of ControllerCommand.diagnostics
