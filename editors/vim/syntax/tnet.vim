" Vim syntax file
" Language: tnet, the task-knowledge language of thinknet-dsl (*.tnet)

if exists('b:current_syntax')
  finish
endif

let s:cpo_save = &cpo
set cpo&vim

" Keywords are reserved only where the grammar expects them: declarations at the top level,
" statements inside `{ ... }`, and none inside `( ... )`.
syn keyword tnetDeclaration domain import type predicate constant action task manager planner robot problem example test
syn keyword tnetStatement contained subtasks sequence until rule clarify requires effect skill
syn keyword tnetStatement contained tasks model template can limit describe objects init goal task aka
syn keyword tnetStatement contained input output problem replay assert check
syn keyword tnetExpectation contained solvable reached plan equals steps expands
" `contains` is an argument of :syn keyword, so it is a match
syn match tnetExpectation contained /\<contains\>/
syn keyword tnetStatement for
syn keyword tnetOperatorWord contained not forall
syn keyword tnetBoolean true false
syn keyword tnetTodo contained TODO FIXME XXX NOTE

syn match tnetNumber /-\=\<\d\+\>/
syn match tnetFloat /-\=\%(\<\d\+\.\d*\|\.\d\+\)\%([eE][-+]\=\d\+\)\=\|-\=\<\d\+[eE][-+]\=\d\+\>/
syn match tnetOperator contained /[|?*+]\|[<>=]=\=\|!=/
syn match tnetWildcard contained /\<_\>/

" names by their place: parameters and arguments before `:` or `=`, types after `:`,
" task words after `task`/`action`, before `(` and (by the naming convention) CapWords
syn match tnetParam contained /\<\h\w*\ze\s*[:=]/
syn match tnetType /\%(:\s*\)\@<=\h\w*/
syn match tnetType /\%(\<type\s\+\%(\h\w*\s*,\s*\)*\)\@<=\h\w*/
syn match tnetBuiltinType /\%(:\s*\|\<list\s*\[\s*\)\@<=\<\%(text\|int\|float\|bool\|list\)\>/
syn match tnetCall /\<\h\w*\ze\s*(/
syn match tnetSkill /\%(\<\h\w*\.\)\+\h\w*/
syn match tnetPredicate /\%(\<predicate\s\+\)\@<=\h\w*/
syn match tnetConstant /\%(\<constant\s\+\%(\h\w*\s*,\s*\)*\)\@<=\h\w*/
syn match tnetTaskWord /\<\u\w*\>/
syn match tnetTaskWord /\%(\<\%(task\|action\)\s\+\)\@<=\h\w*/

syn match tnetEscapeError contained /\\./
syn match tnetEscape contained /\\\%(["\\/nrt0]\|u\x\{4}\)/
syn region tnetString start=/"/ skip=/\\./ end=/"\|$/ contains=tnetEscape,tnetEscapeError
syn region tnetLongString start=/"""/ skip=/\\./ end=/"""/ contains=tnetEscape,tnetEscapeError fold

syn match tnetSuppression contained /tnet:\s*ignore\%(\[[^]]*\]\)\=/
syn match tnetComment "//.*$" contains=tnetTodo,tnetSuppression,@Spell
syn match tnetDocComment "///\%(/\)\@!.*$" contains=tnetTodo,@Spell

" Vim's keywords outrank matches that start where they do: these start at the blank before a
" name, so that `plan = ...` or `clarify plan` show a parameter, not the keyword `plan`.
syn match tnetAssignment contained transparent contains=tnetParam /\%(^\|[,{(]\@<=\)\s*\h\w*\ze\s*=\%(=\)\@!/
syn match tnetClarified contained transparent contains=tnetParam /\%(\<clarify\)\@<=\s\+\h\w*/

syn cluster tnetCommon contains=tnetComment,tnetDocComment,tnetString,tnetLongString,tnetNumber,tnetFloat,tnetBoolean
syn cluster tnetCommon add=tnetSkill,tnetParam,tnetType,tnetBuiltinType,tnetCall,tnetTaskWord,tnetOperator,tnetWildcard
syn region tnetParens matchgroup=tnetDelimiter start=/(/ end=/)/ contains=@tnetCommon,tnetParens transparent
syn region tnetBlock matchgroup=tnetDelimiter start=/{/ end=/}/ transparent fold
      \ contains=@tnetCommon,tnetParens,tnetBlock,tnetStatement,tnetExpectation,tnetOperatorWord,tnetAssignment,tnetClarified
syn sync fromstart

hi def link tnetDeclaration Structure
hi def link tnetStatement Statement
hi def link tnetExpectation Keyword
hi def link tnetOperatorWord Operator
hi def link tnetBoolean Boolean
hi def link tnetTodo Todo
hi def link tnetNumber Number
hi def link tnetFloat Float
hi def link tnetOperator Operator
hi def link tnetWildcard Special
hi def link tnetParam Identifier
hi def link tnetType Type
hi def link tnetBuiltinType Type
hi def link tnetCall Function
hi def link tnetSkill Function
hi def link tnetPredicate Function
hi def link tnetConstant Constant
hi def link tnetTaskWord Function
hi def link tnetEscapeError Error
hi def link tnetEscape SpecialChar
hi def link tnetString String
hi def link tnetLongString String
hi def link tnetSuppression PreProc
hi def link tnetComment Comment
hi def link tnetDocComment SpecialComment
hi def link tnetDelimiter Delimiter

let b:current_syntax = 'tnet'

let &cpo = s:cpo_save
unlet s:cpo_save
